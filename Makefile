# jaxplan: `make test` and `make train` set everything up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install test lint train train-default train-mixture train-mixture-pqn tune-planners evaluate evaluate-mixture-pqn evaluate-validation readme \
	tune-trackers train-sensing noise-study noise-study-validation train-mixture-pqn-rerun noise-study-ensemble \
	noise-study-ensemble-validation train-tracks noise-study-tracks-validation \
	train-tracks-medium noise-study-tracks-medium-validation train-tracks-finetune \
	noise-study-tracks-finetune-validation noise-study-tracks train-tracks-finetune-more \
	noise-study-tracks-finetune-more-validation train-tracks-finetune-third noise-study-tracks-finetune-third-validation \
	noise-study-tracks-third noise-study-tracks-finetune-members noise-study-tracks-third-confirm \
	bench-env bench-train bench-update bench-threshold bench-scaling bench-compat bench-sensing bench-suite clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# One pytest worker per core: compiling dominates the suite, and XLA compiles each program on one thread.
# --dist loadgroup keeps the tests that share one tiny finished run on one worker, which builds it once.
test: $(STAMP)
	$(PY) -m pytest -n auto --dist loadgroup

lint: $(STAMP)
	$(PY) -m ruff check jaxplan tests benchmarks

train: $(STAMP)
	$(PY) -m jaxplan.train

# The README's two DQNs; each run's config, validation check, metrics and curves are copied to docs/runs/.
record = mkdir -p docs/runs/$(1) && $(PY) -m jaxplan.plot runs/$(1) && \
	cp $(foreach f,config.json eval.json metrics.csv loss.png mean_q.png curves.png,runs/$(1)/$(f)) docs/runs/$(1)/

train-default: $(STAMP)
	$(PY) -m jaxplan.train --run-dir runs/crossing-default
	$(call record,crossing-default)

train-mixture: $(STAMP)
	$(PY) -m jaxplan.train --preset mixture --run-dir runs/mixture
	$(call record,mixture)

# One PQN policy for every scenario (issue 10's headline), three seeds vmapped in one program.
train-mixture-pqn: $(STAMP)
	$(PY) -m jaxplan.train --preset mixture-pqn --num-seeds 3 --run-dir runs/mixture-pqn
	$(call record,mixture-pqn)

tune-planners: $(STAMP)
	$(PY) -m jaxplan.tune_planners

# Sensing noise (README, "Sensing noise"): tracker gains on validation, one policy trained under noise, and every
# method at every level (each learned policy on its reports and, +tracks, on a tracker's tracks); the test-split
# study is logged like `make evaluate` and copied to docs/sensing/.
tune-trackers: $(STAMP)
	$(PY) -m jaxplan.tune_trackers

train-sensing: $(STAMP)
	$(PY) -m jaxplan.train --preset mixture-pqn-sensing --num-seeds 3 --run-dir runs/mixture-pqn-sensing
	$(call record,mixture-pqn-sensing)

noise-study-validation: $(STAMP)
	$(PY) -m jaxplan.noise_study --policy runs/mixture-pqn-sensing --policy runs/mixture-pqn --tracks \
		--out results/noise-validation

# keep_study: a study's results.json and results.md in folder $(1), and its files $(3) there, copied to folder $(2).
keep_study = mkdir -p $(2) && cp $(addprefix $(1)/,results.json results.md $(3)) $(2)/
noise-study: $(STAMP)
	$(PY) -m jaxplan.noise_study --split test --policy runs/mixture-pqn-sensing --policy runs/mixture-pqn --tracks \
		--out results/noise-test
	$(call keep_study,results/noise-test,docs/sensing,success_vs_noise.png)

# The mixture-pqn recipe trained again (three new seeds; its config, check, curves and final params are kept in
# docs/runs/mixture-pqn-rerun/, so the looks below need no retraining), read through its tracks at `medium` on
# validation: the ensemble (the argmax of the members' mean Q) and the member chosen on its own check, each with
# the tracker's defaults and a grid of gains; the highest mean success is the test look's learned policy
# (docs/ablations/ensemble_tracked_image/). The look itself is logged and copied to docs/sensing/ensemble/.
RERUN := docs/runs/mixture-pqn-rerun
LEARNED_TRACKER := alpha=0.7,beta=0.3,gate=1.5,confirm_hits=2
train-mixture-pqn-rerun: $(STAMP)
	$(PY) -m jaxplan.train --preset mixture-pqn --num-seeds 3 --run-dir runs/mixture-pqn-rerun
	$(call record,mixture-pqn-rerun)
	mkdir -p $(RERUN)/params && cp runs/mixture-pqn-rerun/params/491520.msgpack* $(RERUN)/params/

noise-study-ensemble-validation: $(STAMP)
	$(PY) -m jaxplan.noise_study --policy $(RERUN) --seed-index ensemble --tracks --levels medium \
		--out results/ensemble-validation/ensemble
	$(PY) -m jaxplan.noise_study --policy $(RERUN) --seed-index chosen --tracks --levels medium \
		--policy potential_field --out results/ensemble-validation/chosen
	$(PY) -m jaxplan.tune_learned_tracker --policy $(RERUN) --seed-index ensemble --out results/learned-tracker/ensemble.json
	$(PY) -m jaxplan.tune_learned_tracker --policy $(RERUN) --seed-index chosen --out results/learned-tracker/chosen.json

noise-study-ensemble: $(STAMP)
	$(PY) -m jaxplan.noise_study --split test --policy $(RERUN) --seed-index ensemble --tracks \
		--tracker $(LEARNED_TRACKER) --out results/noise-test-ensemble
	$(call keep_study,results/noise-test-ensemble,docs/sensing/ensemble,success_vs_noise.png)

# The mixture-pqn recipe trained on images of the tracks (the world's own tracker, sensing_tracker 1), under the
# randomised noise of mixture-pqn-sensing; kept with its final params in docs/runs/mixture-pqn-tracks/. On
# validation at `medium`, 200 episodes a scenario, three candidates: its ensemble, its member chosen on its own
# check, and the previous look's policy (the rerun's ensemble through a tracker with the gains above). The rule,
# fixed before any of them ran: the most scenarios on which the interval reaches every tracked planner's rate
# (the planners of the first line's record), ties to mean success (tests/test_readme.py checks the choice). The
# records are copied to docs/ablations/tracks_training/; a winner would get its test look, logged, like the above.
# train_kept: preset $(1) trained in three seeds into runs/$(1), its record and its final params (env step $(2))
# kept in docs/runs/$(1)/. validate_tracks: kept run $(1)'s ensemble and chosen member at `medium` on validation,
# into results/tracks-validation/$(2)<member>, copied to docs/ablations/tracks_training/.
train_kept = $(PY) -m jaxplan.train --preset $(1) --num-seeds 3 --run-dir runs/$(1) && $(call record,$(1)) && \
	mkdir -p docs/runs/$(1)/params && cp runs/$(1)/params/$(2).msgpack* docs/runs/$(1)/params/
keep_validation = for d in $(1); do $(call keep_study,results/tracks-validation/$$d,docs/ablations/tracks_training/$$d); \
	done
validate_tracks = for member in ensemble chosen; do $(PY) -m jaxplan.noise_study --policy $(1) --seed-index $$member \
	--levels medium --policy potential_field --out results/tracks-validation/$(2)$$member || exit 1; done && \
	$(call keep_validation,$(2)ensemble $(2)chosen)
TRACKS := docs/runs/mixture-pqn-tracks
train-tracks: $(STAMP)
	$(call train_kept,mixture-pqn-tracks,491520)

noise-study-tracks-validation: $(STAMP)
	$(PY) -m jaxplan.noise_study --policy $(TRACKS) --seed-index ensemble --levels medium \
		--out results/tracks-validation/ensemble
	$(PY) -m jaxplan.noise_study --policy $(TRACKS) --seed-index chosen --levels medium \
		--policy potential_field --out results/tracks-validation/chosen
	$(PY) -m jaxplan.noise_study --policy $(RERUN) --seed-index ensemble --tracks --tracker $(LEARNED_TRACKER) \
		--levels medium --policy potential_field --out results/tracks-validation/previous
	$(call keep_validation,ensemble chosen previous)

# The same recipe on tracks with the noise drawn below `medium`, after the run above lost on validation; its
# ensemble and chosen member against the best candidate so far, by the same rule.
TRACKS_MEDIUM := docs/runs/mixture-pqn-tracks-medium
train-tracks-medium: $(STAMP)
	$(call train_kept,mixture-pqn-tracks-medium,491520)

noise-study-tracks-medium-validation: $(STAMP)
	$(call validate_tracks,$(TRACKS_MEDIUM),medium-)

# The rerun's members fine-tuned on the tracks (init_params), after both runs from scratch lost; the same rule.
TRACKS_FINETUNE := docs/runs/mixture-pqn-tracks-finetune
train-tracks-finetune: $(STAMP)
	$(call train_kept,mixture-pqn-tracks-finetune,245760)

noise-study-tracks-finetune-validation: $(STAMP)
	$(call validate_tracks,$(TRACKS_FINETUNE),finetune-)

# The fine-tune continued for another budget (init_params the fine-tune), after the fine-tune's ensemble missed only
# the trap on validation; its ensemble and chosen member against the candidates above, by the same rule.
TRACKS_MORE := docs/runs/mixture-pqn-tracks-finetune-more
train-tracks-finetune-more: $(STAMP)
	$(call train_kept,mixture-pqn-tracks-finetune-more,245760)

noise-study-tracks-finetune-more-validation: $(STAMP)
	$(call validate_tracks,$(TRACKS_MORE),finetune-more-)

# Why the fine-tune's ensemble stalls in the trap: each of its members alone there, at `medium` on validation, into
# docs/ablations/tracks_members/ (not candidates: the trap only).
noise-study-tracks-finetune-members: $(STAMP)
	for member in 0 1 2; do $(PY) -m jaxplan.noise_study --policy $(TRACKS_FINETUNE) --seed-index $$member \
		--scenarios trap --levels medium --policy vortex_field --out results/tracks-members/seed$$member || exit 1; \
		$(call keep_study,results/tracks-members/seed$$member,docs/ablations/tracks_members/seed$$member); done

# A third budget from the continued fine-tune, after its ensemble still stalled in 3% of the trap's validation
# episodes; the same rule. From here on a candidate gets a test look only if it reaches every tracked planner on
# all seven scenarios on validation: the third look already showed what six of seven gives on test.
TRACKS_THIRD := docs/runs/mixture-pqn-tracks-finetune-third
train-tracks-finetune-third: $(STAMP)
	$(call train_kept,mixture-pqn-tracks-finetune-third,245760)

noise-study-tracks-finetune-third-validation: $(STAMP)
	$(call validate_tracks,$(TRACKS_THIRD),finetune-third-)

# The third look: the candidate the rule chose on validation (report.validation_candidates' first; a test keeps the
# two equal), at every level on the test split, logged, copied to docs/sensing/tracks/.
TRACKS_LOOK := --policy $(TRACKS_FINETUNE) --seed-index ensemble
noise-study-tracks: $(STAMP)
	$(PY) -m jaxplan.noise_study --split test $(TRACKS_LOOK) --out results/noise-test-tracks
	$(call keep_study,results/noise-test-tracks,docs/sensing/tracks,success_vs_noise.png)

# The fourth look: the first candidate to reach every tracked planner on all seven scenarios on validation, the
# third budget's member chosen on its own check (report.validation_candidates' first), at every level on the test
# split, logged, copied to docs/sensing/third/.
THIRD_LOOK := --policy $(TRACKS_THIRD) --seed-index chosen
noise-study-tracks-third: $(STAMP)
	$(PY) -m jaxplan.noise_study --split test $(THIRD_LOOK) --out results/noise-test-third
	$(call keep_study,results/noise-test-third,docs/sensing/third,success_vs_noise.png)

# A confirmation of the fourth look, declared before it ran: the same policy and the planners at `medium` only, on
# 500 test episodes a scenario, the look's 200 and 300 more that no sensing look has played; logged, copied to
# docs/sensing/third/confirm/.
noise-study-tracks-third-confirm: $(STAMP)
	$(PY) -m jaxplan.noise_study --split test $(THIRD_LOOK) --levels medium --episodes 500 \
		--out results/noise-test-third-confirm
	$(call keep_study,results/noise-test-third-confirm,docs/sensing/third/confirm)

# The README's comparison, on the test split (the run is logged in docs/test_split_log.jsonl): every trained
# policy (each seed of a multi-seed run its own column) and every planner on 500 episodes per suite scenario;
# the tables go to docs/, the videos stay in results/test.
PLANNER_NAMES := reference_follower potential_field vortex_field velocity_obstacle dynamic_window
LEARNED_RUNS ?= runs/mixture runs/crossing-default runs/mixture-pqn
evaluate: $(STAMP)
	$(PY) -m jaxplan.evaluate --split test $(foreach r,$(LEARNED_RUNS),--policy $(r)) --seed-index all \
		$(foreach p,$(PLANNER_NAMES),--policy $(p)) --video 2 --out results/test
	cp results/test/results.json results/test/results.md docs/

# Only the three mixture-pqn seeds on the test split (logged), merged into the committed comparison beside the
# methods measured at its earlier look, each column keeping the provenance of its own look.
evaluate-mixture-pqn: $(STAMP)
	$(PY) -m jaxplan.evaluate --split test --policy runs/mixture-pqn --seed-index all --video 1 \
		--out results/test-mixture-pqn
	$(PY) -m jaxplan.evaluate --compare docs/results.json results/test-mixture-pqn/results.json --out results/test-all
	cp results/test-all/results.json results/test-all/results.md docs/

# The same on the validation split: for every design choice; never logged, never reported as final.
evaluate-validation: $(STAMP)
	$(PY) -m jaxplan.evaluate $(foreach p,$(PLANNER_NAMES),--policy $(p)) $(foreach r,$(LEARNED_RUNS),--policy $(r)) \
		--seed-index all --out results/validation

# Rewrite the README's generated blocks from the committed results files (a test checks they agree).
readme: $(STAMP)
	$(PY) -m jaxplan.report

bench-env: $(STAMP)
	$(PY) benchmarks/env_throughput.py

# The PyTorch baseline is optional: without torch the benchmark skips that comparison.
bench-train: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch baseline"
	$(PY) benchmarks/train_throughput.py

# The Q-network's update and acting forward, each JAX implementation against PyTorch float32 and bfloat16.
bench-update: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch rows"
	$(PY) benchmarks/update_throughput.py

# Wall-clock time to a greedy success rate on crossing's validation episodes: DQN default against PQN.
bench-threshold: $(STAMP)
	$(PY) -m pip install --quiet torch==2.13.0 || echo "torch not installed: skipping the PyTorch estimate"
	$(PY) benchmarks/time_to_threshold.py

# Throughput against the device count (forced host devices on a CPU-only machine; --real on accelerators).
bench-scaling: $(STAMP)
	$(PY) benchmarks/scaling.py

# Short runs through each adapter: jaxplan's trainer on gymnax's CartPole, rejax's PPO and SB3's PPO on jaxplan.
bench-sensing: $(STAMP)
	$(PY) benchmarks/sensing_cost.py

bench-compat: $(STAMP)
	$(PY) -m pip install --quiet rejax==0.1.3 stable-baselines3==2.9.2 torch==2.13.0
	$(PY) benchmarks/compat_runs.py

# The suite's size and time from a fresh clone of HEAD, as CI runs it.
bench-suite: $(STAMP)
	$(PY) benchmarks/suite_time.py

clean:
	rm -rf $(VENV) *.egg-info
