# stepcli: every target sets itself up in .venv on a machine with only Python 3.11.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT := out

.PHONY: demo test bench fuzz fit db clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[dev,plot]'
	touch $@

demo: $(STAMP)
	@mkdir -p $(OUT)
	$(BIN)/stepcli inspect sample_bvh/cmu_131_01_start.bvh
	@echo "demo: output above"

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

$(BLENDER_STAMP):
	$(PY) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install -q 'bpy==5.0.1'
	touch $@

blender: $(BLENDER_STAMP)
