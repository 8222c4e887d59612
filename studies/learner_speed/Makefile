# The learner-speed study's steps (issue 33); run from this folder: `make STEP`. Each recipe runs from the
# repository root. BASE is a checkout of the baseline commit (`git worktree add /tmp/base 4bb3db5`).
include ../common.mk
BASE ?= /tmp/base

.PHONY: profile profile-baseline speed-ab env-speed-ab onednn-build onednn-compare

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
