# What every study's Makefile shares. A study's steps run from its folder (`cd studies/NAME && make STEP`), each
# recipe in one shell from the repository root, where its records live (docs/, runs/, results/).
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))..)
PY := $(ROOT)/.venv/bin/python
TEST_LOG := docs/test_split_log.jsonl
SHELL := /bin/bash
.SHELLFLAGS := -ec
.ONESHELL:

# Every macro below is one && chain ended by `|| exit 1`: under `-e` bash stops for a failure only in a chain's last
# command, so without it a failed copy early in a chain (or in a loop's earlier pass) would go unnoticed.

# record: run folder runs/$(1)'s config, validation check, metrics and curves, copied to docs/runs/$(1)/.
record = mkdir -p docs/runs/$(1) && $(PY) -m jaxplan.plot runs/$(1) && \
	cp $(foreach f,config.json eval.json metrics.csv loss.png mean_q.png curves.png,runs/$(1)/$(f)) docs/runs/$(1)/ \
	|| exit 1
# keep_study: a study's results.json and results.md in folder $(1), and its files $(3) there, copied to folder $(2).
keep_study = mkdir -p $(2) && cp $(addprefix $(1)/,results.json results.md $(3)) $(2)/ || exit 1
# keep_sweep: a sweep folder $(1)'s summary and each setting's config, validation check and metrics, copied to $(2).
keep_sweep = mkdir -p $(2) && cp $(1)/summary.json $(1)/summary.md $(1)/sweep.json $(2)/ && \
	for d in $(1)/settings/*/; do mkdir -p $(2)/settings/$$(basename $$d) && \
	cp $$d*.json $$d*.csv $(2)/settings/$$(basename $$d)/ || exit 1; done || exit 1
