# Two commands do all set-up: `make demo` and `make test`. Both install what they need first.
VENV := .venv
PY := $(VENV)/bin/python
OUT ?= out/demo

.PHONY: install demo test bench doctor clean

install:
	@bash scripts/install.sh

demo: install
	@$(VENV)/bin/tacsim demo --out $(OUT)

# The tests also cover the optional extras (Ray), so they install them.
test:
	@bash scripts/install.sh --extras
	@$(PY) -m pytest -q $(PYTEST_ARGS)

bench: install
	@for b in bench/bench_*.py; do $(PY) $$b; done

doctor: install
	@$(VENV)/bin/tacsim doctor

clean:
	rm -rf $(VENV) out .pytest_cache
