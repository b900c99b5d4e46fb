# odad — every target creates .venv on first use and installs the project into it.
VENV   ?= .venv
PY     := $(VENV)/bin/python
ODAD   := $(VENV)/bin/odad
STAMP  := $(VENV)/.installed-stamp

.PHONY: install demo test lint figures figures-quick bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev,dask]"
	touch $(STAMP)

demo: install
	$(ODAD) validate scenarios/mag-od-ekf.yaml
	$(ODAD) run scenarios/mag-od-ekf.yaml --runs 20 --out results/demo --force
	@echo "results in results/demo: manifest.json runs.parquet timeseries.parquet figures/"

lint: install
	$(VENV)/bin/ruff check odad tests benchmarks
	$(VENV)/bin/lint-imports

test: install lint
	$(VENV)/bin/pytest -n 2

figures-quick: install
	$(ODAD) figures --quick --check --out results/figures-quick

figures: install
	$(ODAD) figures --check --out results/figures
	mkdir -p docs/figures && cp results/figures/*.png docs/figures/
	cp results/figures/campaigns/mag-od-ekf/figures/position_error.png docs/figures/mag-od-ekf-position_error.png
	cp results/figures/campaigns/mag-od-ekf/figures/nees.png docs/figures/mag-od-ekf-nees.png

bench: install
	$(PY) benchmarks/bench_campaign.py
	$(PY) benchmarks/bench_campaign.py --scenario mag-gyro-parallel.yaml --steps 2000

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
