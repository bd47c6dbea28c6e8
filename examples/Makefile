# A stepcli pipeline to copy: pairs of standing clips -> stepping transitions,
# each checked against a committed reference with `stepcli diff`.
#
#   make              build every transition and check it (a second run does nothing)
#   make plots        draw each transition's report as a PNG
#   make batch        the same transitions in parallel processes with `stepcli batch`
#   make references   accept the current outputs as the new references
#   make clean        remove out/
#
# Outputs are written atomically by stepcli, so an interrupted make leaves no
# half-written clip that a later run would take as up to date.

STEPCLI ?= $(firstword $(wildcard ../.venv/bin/stepcli) stepcli)
CLIPS := clips
OUT := out
REF := references

# A transition named A--B steps from the last frame of clips/A.bvh into the
# first frame of clips/B.bvh.
PAIRS := 131_01_end--131_02_start 131_02_end--131_03_start 131_03_end--131_01_start

# Per-pair options, as on the `stepcli transition` command line.
$(OUT)/131_02_end--131_03_start.bvh: OPTIONS = --duration 0.9

.PHONY: all transitions check plots batch references clean
.DELETE_ON_ERROR:

all: check

transitions: $(PAIRS:%=$(OUT)/%.bvh)
check: $(PAIRS:%=$(OUT)/%.checked)
plots: $(PAIRS:%=$(OUT)/%.png)

# The two clips of a pair: $(call clip,1,A--B) is clips/A.bvh.
clip = $(CLIPS)/$(word $1,$(subst --, ,$2)).bvh

.SECONDEXPANSION:

# One run writes both the clip and its report (a pattern rule with two targets).
$(OUT)/%.bvh $(OUT)/%.json: $$(call clip,1,$$*) $$(call clip,2,$$*) | $(OUT)
	$(STEPCLI) transition $(word 1,$^) $(word 2,$^) -o $(OUT)/$*.bvh --report $(OUT)/$*.json $(OPTIONS)

# The stamp exists only while the diff passes (stepcli diff exits 1 on a mismatch).
$(OUT)/%.checked: $(OUT)/%.bvh $(REF)/%.bvh
	@rm -f $@
	$(STEPCLI) diff $^
	touch $@

$(OUT)/%.png: $(OUT)/%.json
	$(STEPCLI) plot $< -o $@

$(OUT):
	mkdir -p $@

batch: jobs.csv $(wildcard $(CLIPS)/*.bvh)
	$(STEPCLI) batch jobs.csv -o $(OUT)/batch

references: transitions
	cp $(PAIRS:%=$(OUT)/%.bvh) $(REF)/

clean:
	rm -rf $(OUT)
