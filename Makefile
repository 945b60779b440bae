# Two entry points for a fresh machine: `make run` (whole workflow on the demo cohort, with its
# SIMULATED robot runs of config/runs.tsv) and
# `make test` (the test suite). Both create the virtual environment first if needed.
# Your own cohort: `make run COHORT=config/mine.tsv`; one setting changed for one run:
# `make run CONFIG='model.r2_min=0.99'` (several: CONFIG='model.r2_min=0.99 plan.kt=2'); more config
# files: `make run CONFIGFILE=config/lab.yaml`; after a killed run: `make unlock`, then `make run` (both with the same COHORT).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
CORES ?= 2
DEMO := raw/demo/.complete
DEMO_RUNS := config/runs.tsv
COHORT ?=
CONFIG ?=
SNAKEMAKE := $(BIN)/snakemake --profile workflow/profiles/local --cores $(CORES)
CONFIGFILE ?=
comma := ,
space := $() $()
# CONFIG='model.r2_min=0.99 plan.kt=2': each section.key=value becomes one --config value
# section={key: value} (Snakemake takes no dot in a key); CONFIG='model={r2_min: 0.99}' and
# top-level CONFIG='raw_root=...' pass as written
section_of = $(firstword $(subst ., ,$(firstword $(subst =, ,$1))))
nested = $(if $(findstring .,$(firstword $(subst =, ,$1))),$(call section_of,$1)={$(subst =,: ,$(patsubst $(call section_of,$1).%,%,$1))},$1)
CONFIG_ARGS := $(if $(findstring ={,$(CONFIG)),'$(CONFIG)',$(foreach setting,$(CONFIG),'$(call nested,$(setting))'))
# CONFIGFILE=config/lab.yaml: more config files, read by the workflow itself as data
OVERRIDES := $(if $(COHORT),cohort=$(COHORT),runs=$(DEMO_RUNS)) $(if $(CONFIGFILE),'configfiles=[$(subst $(space),$(comma) ,$(strip $(CONFIGFILE)))]') $(CONFIG_ARGS)

.PHONY: run unlock test fuzz mutate lint docs docs-pages bench demo clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

$(DEMO): $(STAMP)
	$(BIN)/waistmodel demo-cohort --out raw/demo --runs
	touch $@

# a demo written before the SIMULATED robot runs existed gets them
raw/demo/runs.tsv: | $(STAMP)
	$(BIN)/waistmodel demo-cohort --out raw/demo --runs

demo: $(DEMO)

# CONFIG must be section.key=value (or section={key: value}, or a top-level key=value): anything
# else is one line, not a traceback
ifneq ($(strip $(CONFIG)),)
ifneq ($(words $(CONFIG)),$(words $(foreach setting,$(CONFIG),$(findstring =,$(setting)))))
ifeq ($(findstring ={,$(CONFIG)),)
$(error CONFIG='$(CONFIG)' is not key=value; use e.g. CONFIG='model.r2_min=0.99' (section.key=value, any key of config/config.yaml) or several: CONFIG='model.r2_min=0.99 plan.kt=2')
endif
endif
endif
# a run stopped by a lock a killed run left behind says how to remove it, as make spells it
LOCK_HINT = if ls .snakemake/locks/* >/dev/null 2>&1; then echo "make: the folder is still locked by a run that was killed; if no other run is going on, run 'make unlock$(if $(COHORT), COHORT=$(COHORT))', then 'make run' again" >&2; fi

# the demo cohort is written only when the run uses the demo sheet
run: $(STAMP) $(if $(COHORT),,$(DEMO) raw/demo/runs.tsv)
	$(SNAKEMAKE) $(if $(strip $(OVERRIDES)),--config $(OVERRIDES)) || { status=$$?; $(LOCK_HINT); exit $$status; }

unlock: $(STAMP)
	$(SNAKEMAKE) --unlock $(if $(strip $(OVERRIDES)),--config $(OVERRIDES))

test: $(STAMP)
	$(BIN)/pytest -q -n $(CORES) --dist loadfile

# the property-based tests with 50 times CI's budget and fresh random inputs (docs/development.md)
fuzz: $(STAMP)
	WAISTMODEL_FUZZ_SCALE=50 $(BIN)/pytest -q -k fuzz

# mutation testing of the core numerical modules against the fast tests (docs/development.md)
mutate: $(STAMP)
	$(BIN)/python tests/mutation/run.py

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check . && $(BIN)/snakefmt --check Snakefile workflow/rules

# the documentation site, offline and strict (a broken link or a page missing from the nav fails)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# the generated reference sections of docs/cli.md and docs/configuration.md, written into the pages
# from the parser and the schemas (tests/test_generated_docs.py fails when they are out of date)
docs-pages: $(STAMP)
	PYTHONPATH=workflow/src $(BIN)/python docs/hooks.py

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf results .snakemake site
