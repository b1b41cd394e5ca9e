# Everything a fresh clone needs: Python 3.11, pip and make.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The suite and the benchmarks run on the heap allocator the hpm command
# starts on (hpm.analysis.cli.launch; HPM_ALLOCATOR=system opts out).
LAUNCH := $(BIN)/python -m hpm.analysis.cli.launch

.PHONY: install reproduce test bench bench-allocator bench-instructions clean browser

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found; set PYTHON=/path/to/python3.11"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

reproduce: $(STAMP)
	$(BIN)/hpm reproduce --out results

# The browser test needs Chromium (Debian package); installed here when root.
browser:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "chromium not installed: the browser test will be skipped"; }

# One xdist worker per core; tests marked xdist_group(name=...) run on one
# worker in turn (those that start processes of their own: both_cores).
test: $(STAMP) browser
	$(LAUNCH) -m pytest -q -n auto --dist loadgroup

bench: $(STAMP)
	$(LAUNCH) benchmarks/bench.py

# mimalloc against glibc malloc; starts each process on its allocator itself.
bench-allocator: $(STAMP)
	$(BIN)/python benchmarks/allocator.py

# Instruction counts (valgrind, a Debian package; installed here when root).
bench-instructions: $(STAMP)
	@command -v valgrind >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null); }
	$(BIN)/python benchmarks/instructions.py

clean:
	rm -rf $(VENV) results build *.egg-info
