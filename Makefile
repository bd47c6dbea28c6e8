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
