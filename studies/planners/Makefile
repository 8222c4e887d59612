# The planner comparison (README.md of this folder): the planners tuned on validation, the learned policies
# trained, and every method on the test split (logged). Run each step from this folder: `make STEP`.
include ../common.mk

.PHONY: tune-planners train-default train-mixture train-mixture-pqn evaluate evaluate-mixture-pqn evaluate-validation

PLANNER_NAMES := reference_follower potential_field vortex_field velocity_obstacle dynamic_window
LEARNED_RUNS ?= runs/mixture runs/crossing-default runs/mixture-pqn

tune-planners:
	cd $(ROOT)
	$(PY) -m studies.planners.tune_planners

train-default:
	cd $(ROOT)
	$(PY) -m jaxplan.train --run-dir runs/crossing-default
	$(call record,crossing-default)

train-mixture:
	cd $(ROOT)
	$(PY) -m jaxplan.train --preset mixture --run-dir runs/mixture
	$(call record,mixture)

# One PQN policy for every scenario, three seeds vmapped in one program.
train-mixture-pqn:
	cd $(ROOT)
	$(PY) -m jaxplan.train --preset mixture-pqn --num-seeds 3 --run-dir runs/mixture-pqn
	$(call record,mixture-pqn)

# The comparison on the test split (logged in docs/test_split_log.jsonl): every trained policy (each seed of a
# multi-seed run its own column) and every planner on 500 episodes per suite scenario; the tables go to docs/, the
# videos stay in results/test.
evaluate:
	cd $(ROOT)
	$(PY) -m jaxplan.evaluate --split test --test-log $(TEST_LOG) $(foreach r,$(LEARNED_RUNS),--policy $(r)) \
		--seed-index all $(foreach p,$(PLANNER_NAMES),--policy $(p)) --video 2 --out results/test
	cp results/test/results.json results/test/results.md docs/

# Only the three mixture-pqn seeds on the test split (logged), merged into the committed comparison beside the
# methods measured at its earlier look, each column keeping the provenance of its own look.
evaluate-mixture-pqn:
	cd $(ROOT)
	$(PY) -m jaxplan.evaluate --split test --test-log $(TEST_LOG) --policy runs/mixture-pqn --seed-index all \
		--video 1 --out results/test-mixture-pqn
	$(PY) -m jaxplan.evaluate --compare docs/results.json results/test-mixture-pqn/results.json --out results/test-all
	cp results/test-all/results.json results/test-all/results.md docs/

# The same on the validation split: for every design choice; never logged, never reported as final.
evaluate-validation:
	cd $(ROOT)
	$(PY) -m jaxplan.evaluate $(foreach p,$(PLANNER_NAMES),--policy $(p)) $(foreach r,$(LEARNED_RUNS),--policy $(r)) \
		--seed-index all --out results/validation
