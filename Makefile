# stepcli: every target sets itself up in .venv on a machine with only Python 3.11.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT := out

.PHONY: demo test bench fuzz fit db db-local clean results check-results browser viewer-lib docs

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[dev,plot]'
	touch $@

DEMO_A := sample_bvh/cmu_131_01_start.bvh
DEMO_B := sample_bvh/cmu_131_01_end.bvh
# The CMU sample's unit, 1/0.45 inch (CMU's ASF length unit, kept by the cgspeed BVH conversion):
# no unit a BVH can name, so without --units it is inferred from the leg length, with a warning (README).
DEMO_UNITS := 0.05644

demo: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/stepcli inspect $(DEMO_A) --units $(DEMO_UNITS)
	$(BIN)/stepcli transition $(DEMO_A) $(DEMO_B) --units $(DEMO_UNITS) -o $(OUT)/demo_step.bvh --report $(OUT)/demo_step.json --plot $(OUT)/demo_step.png --view $(OUT)/demo_step.html
	$(BIN)/stepcli sheet $(OUT)/demo_step.bvh --report $(OUT)/demo_step.json -o $(OUT)/demo_step_sheet.png
	$(BIN)/stepcli transition $(DEMO_A) $(DEMO_B) --units $(DEMO_UNITS) --concat -o $(OUT)/demo_step_concat.bvh
	$(BIN)/stepcli transition $(DEMO_A) $(DEMO_B) --units $(DEMO_UNITS) --method blend -o $(OUT)/demo_blend.bvh --report $(OUT)/demo_blend.json
	$(BIN)/stepcli transition sample_bvh/reactidle_000_a.bvh sample_bvh/reactidle_000_b.bvh -o $(OUT)/demo_reactidle.bvh --report $(OUT)/demo_reactidle.json --plot $(OUT)/demo_reactidle.png
	@echo
	@echo "demo: wrote $(OUT)/demo_step.bvh (the stepping transition, CMU 131: A's stance into B's),"
	@echo "      $(OUT)/demo_step.json (report) and $(OUT)/demo_step.png (top view, foot and COM speeds),"
	@echo "      $(OUT)/demo_step_concat.bvh (A, the step, then B as one clip),"
	@echo "      $(OUT)/demo_blend.bvh (the naive blend, for comparison: watch its support foot slide),"
	@echo "      $(OUT)/demo_reactidle.bvh/.json/.png (a second skeleton: metres, no toes)."
	@echo "      $(OUT)/demo_step_sheet.png (contact sheet: side and top views of 8 frames)."
	@echo "viewer page (open it in a web browser): $(abspath $(OUT)/demo_step.html)"

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python -m bench

clean:
	rm -rf $(OUT) .pytest_cache

# FBX reading: the optional `fbx` extra (pufbx builds ufbx from source, ~3.5 min once).
FBX_STAMP := $(VENV)/.fbx-stamp
# Blender as a module, only for tests that check stepcli's FBX against Blender: GPL, so it
# lives in its own venv and runs as a separate program (tools/blender/*.py), never imported.
BLENDER_VENV := .venv-blender
BLENDER_STAMP := $(BLENDER_VENV)/.installed-stamp

.PHONY: fbx blender

$(FBX_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,plot,fbx]'
	touch $@

fbx: $(FBX_STAMP)

# Batch on a Dask cluster: the optional `cluster` extra (dask, distributed), for
# `stepcli batch --scheduler` and its tests (tests/test_batch_cluster.py).
CLUSTER_STAMP := $(VENV)/.cluster-stamp

.PHONY: cluster

$(CLUSTER_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,plot,cluster]'
	touch $@

cluster: $(CLUSTER_STAMP)

$(BLENDER_STAMP):
	$(PY) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install -q 'bpy==5.0.1'
	touch $@

blender: $(BLENDER_STAMP)

# The Blender extension (docs/blender.md): blender_addon/ and the stepcli wheel, one zip in out/.
.PHONY: blender-extension
blender-extension: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/python tools/blender_extension.py $(OUT)

# The shipped parameters: fitted on the captures whose licences allow it (CMU, ReActIdle) only.
fit: $(STAMP)
	$(BIN)/stepcli fit $${STEPCLI_MOCAP:-../shared/mocap}/cmu/*.bvh $${STEPCLI_MOCAP:-../shared/mocap}/reactidle/*.bvh -o stepcli/data/fitted_params.json

# docs/results.md: every subject or source held out in turn (a minute or two on 2 cores).
RESULTS_SOURCES = $${STEPCLI_MOCAP:-../shared/mocap}/*/*.bvh
results: $(STAMP)
	$(BIN)/stepcli evaluate $(RESULTS_SOURCES) -o docs/results.md --database-doc docs/database.md --multistep-doc docs/multistep.md --work $(OUT)/evaluate

# CI: docs/results.md must be what make results prints now.
check-results: $(STAMP)
	$(BIN)/stepcli evaluate $(RESULTS_SOURCES) -o docs/results.md --database-doc docs/database.md --multistep-doc docs/multistep.md --work $(OUT)/evaluate --check

# docs/*.md: every quick generated block run again and rewritten (tools/docblocks.py; tests/test_docs.py
# checks them), docs/multistep.md's plots and docs/results.md's contact sheets of held-out steps. Hash-checked blocks (stored runs of slow commands):
# $(BIN)/python tools/docblocks.py write NAME.
docs: $(STAMP)
	$(BIN)/python tools/docblocks.py write
	$(BIN)/python tools/multistep_figures.py png || test $$? = 75
	$(BIN)/python tools/swing_sheets.py || test $$? = 75

# The bundled step database: only captures whose licences allow shipping (CMU, ReActIdle).
db: $(STAMP)
	$(BIN)/stepcli db build $${STEPCLI_MOCAP:-../shared/mocap}/cmu $${STEPCLI_MOCAP:-../shared/mocap}/reactidle -o stepcli/data/steps --mirror

# A database of every capture you have (Bandai's CC BY-NC ones included) for your own use,
# in out/ and never in the package: stepcli transition ... --db out/steps-local
db-local: $(STAMP)
	$(BIN)/stepcli db build $${STEPCLI_MOCAP:-../shared/mocap}/cmu $${STEPCLI_MOCAP:-../shared/mocap}/reactidle $${STEPCLI_MOCAP:-../shared/mocap}/bandai -o $(OUT)/steps-local --mirror

fuzz: $(STAMP)
	STEPCLI_FUZZ_EXAMPLES=$${STEPCLI_FUZZ_EXAMPLES:-20000} $(BIN)/python -m pytest -q -s tests/test_fuzz_bvh.py
	STEPCLI_FUZZ_TRANSITIONS=$${STEPCLI_FUZZ_TRANSITIONS:-300} STEPCLI_FUZZ_KILLS=$${STEPCLI_FUZZ_KILLS:-10} $(BIN)/python -m pytest -q -s tests/test_fuzz_transition.py tests/test_output_safety.py
	STEPCLI_FUZZ_JOBS=$${STEPCLI_FUZZ_JOBS:-3000} $(BIN)/python -m pytest -q -s tests/test_fuzz_jobs.py

# Headless Chromium and its driver for the viewer's browser tests (tests/test_view_browser.py),
# from Debian's packages; needs root (CI runs as root; developers: sudo make browser).
browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then \
		chromium --version; \
	else \
		apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium chromium-driver; \
	fi

# Refresh the three.js bundled in stepcli/viewer/three/ from the version pinned in tools/viewer/.
viewer-lib:
	tools/viewer/refresh.sh
