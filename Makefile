# The two commands a fresh machine needs: `make demo` and `make test`.
# Both create .venv and install the project into it first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
NETNS := tools/netns
DEMO_ARGS ?=
ifdef CONTROLLER
DEMO_ARGS += --controller $(CONTROLLER)
endif
ifdef SCENARIO
DEMO_ARGS += --scenario $(SCENARIO)
endif

.PHONY: demo test bench lint lcmtypes spy-jar clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)

# The robot walking in simulation under the daemon, two processes over LCM in a
# private network namespace (falls back to one process over memq:// without).
demo: $(STAMP)
	@if $(NETNS) --check; then \
	  $(NETNS) $(PY) -m lddaemon.harness.demo $(DEMO_ARGS); \
	else \
	  echo "network namespaces unavailable: running the demo in one process over memq://"; \
	  $(PY) -m lddaemon.harness.demo --memq $(DEMO_ARGS); \
	fi

test: $(STAMP)
	$(NETNS) $(PY) -m pytest -q

bench: $(STAMP)
	$(NETNS) $(PY) tools/bench.py

lint: $(STAMP)
	$(PY) -m ruff check .

lcmtypes: $(STAMP)
	$(PY) tools/gen_lcmtypes.py

clean:
	rm -rf $(VENV) out
