# The learner-speed study's steps (issue 33); run from this folder: `make STEP`. Each recipe runs from the
# repository root. BASE is a checkout of the baseline commit (`git worktree add /tmp/base 4bb3db5`).
include ../common.mk
BASE ?= /tmp/base

.PHONY: profile profile-baseline speed-ab env-speed-ab onednn-build onednn-compare threshold-screen threshold-ab \
	payoff

# Every phase of DQN's and PQN's env step against the whole: benchmarks/results/learner_profile.json.
profile:
	cd $(ROOT) && $(PY) benchmarks/learner_profile.py

# The same for PQN on BASE's jaxplan: studies/learner_speed/learner_profile_4bb3db5.json.
profile-baseline:
	cd $(ROOT) && PYTHONPATH=$(BASE) $(PY) benchmarks/learner_profile.py --algorithms pqn \
		--out studies/learner_speed/learner_profile_4bb3db5.json

# PQN's whole-learner env steps/s on this checkout and on BASE, alternating: studies/learner_speed/pqn_speed.json.
speed-ab:
	cd $(ROOT) && $(PY) studies/learner_speed/pqn_speed_ab.py --baseline $(BASE)

# The world's batched steps/s on this checkout and on BASE, alternating, and their frames' hashes:
# studies/learner_speed/env_speed.json.
env-speed-ab:
	cd $(ROOT) && $(PY) studies/learner_speed/env_speed_ab.py --baseline $(BASE)

# The oneDNN prototype's library (needs `apt-get install libdnnl-dev` and g++).
onednn-build:
	cd $(ROOT) && PYTHON=$(PY) bash studies/learner_speed/onednn_prototype/build.sh

# The prototype against the patches path: studies/learner_speed/onednn_prototype/result.json.
onednn-compare: onednn-build
	cd $(ROOT) && $(PY) studies/learner_speed/onednn_prototype/compare.py

# The pqn preset's variants to 95% validation success, compile included: threshold_screen.json.
threshold-screen:
	cd $(ROOT) && $(PY) studies/learner_speed/threshold_ab.py screen

# The screen's choice against BASE's preset on fresh seeds, cold and warm: threshold_ab.json.
threshold-ab:
	cd $(ROOT) && $(PY) studies/learner_speed/threshold_ab.py confirm --baseline $(BASE) --candidate preset

# The mixture-pqn recipe for the env steps the whole learner's speed-up buys (491,520 x 1.18, whole chunks of
# 20,480), three seeds in one program; then its members and the velocity obstacle on the same validation
# episodes of the two scenarios where the recipe trailed it: payoff/.
PAYOFF_STEPS := 573440
payoff:
	cd $(ROOT)
	$(PY) -m jaxplan.train --preset mixture-pqn --num-seeds 3 --total-env-steps $(PAYOFF_STEPS) \
		--run-dir runs/mixture-pqn-payoff
	$(PY) -m jaxplan.evaluate --policy runs/mixture-pqn-payoff --seed-index all --policy velocity_obstacle \
		--split validation --episodes 200 --scenarios circle_crossing,random --out results/payoff
	mkdir -p studies/learner_speed/payoff
	cp runs/mixture-pqn-payoff/config.json runs/mixture-pqn-payoff/eval.json studies/learner_speed/payoff/
	cp results/payoff/results.json results/payoff/results.md studies/learner_speed/payoff/
