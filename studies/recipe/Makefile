# The recipe study's steps (issue 35); run from this folder: `make STEP`. Each recipe runs from the repository
# root. Validation only: nothing here reads the test split.
include ../common.mk

.PHONY: diagnose planners-validation sweep-ema sweep-trap-weight sweep-proximity sweep-crowd-weight check check-noisy \
	sweep-env-steps check-long check-noisy-long play-noise

# Where each member of the mixture-pqn rerun fails on the validation episodes, with its training curve.
diagnose:
	cd $(ROOT) && $(PY) studies/recipe/diagnose.py --run docs/runs/mixture-pqn-rerun --out studies/recipe/diagnosis.json

# The true-state planners on the suite's first 200 validation episodes, each episode's outcome kept for pairing.
planners-validation:
	cd $(ROOT) && $(PY) -m jaxplan.evaluate --policy reference_follower --policy potential_field \
		--policy vortex_field --policy velocity_obstacle --policy dynamic_window --episodes 200 \
		--out results/recipe-planners-validation
	$(call keep_study,results/recipe-planners-validation,studies/recipe/planners_validation,)

# Sweep 1: the Polyak average of the parameters (params_ema 0, the recipe; 0.99; 0.999), three fresh seeds each
# (training root 100), in one program; the record (summary, each setting's eval.json, config and metrics) kept.
sweep-ema:
	cd $(ROOT) && $(PY) -m jaxplan.sweep --preset mixture-pqn --seed 100 --num-seeds 3 \
		--set params_ema=0,0.99,0.999 --run-dir sweeps/recipe-ema --overwrite
	$(call keep_sweep,sweeps/recipe-ema,studies/recipe/sweeps/ema)

# Sweep 2: how often the mixture draws the trap (EnvParams.mixture_trap_weight 1, the recipe; 2; 4 for trap and
# trap_escape against 1 for each other component), three fresh seeds each (training root 100), in one program,
# on the recipe as sweep 1's verdict left it (RECIPE_FLAGS).
RECIPE_FLAGS ?= --params-ema 0.99  # sweep 1 replaced the recipe's last iterate by this average
sweep-trap-weight:
	cd $(ROOT) && $(PY) -m jaxplan.sweep --preset mixture-pqn $(RECIPE_FLAGS) --seed 100 --num-seeds 3 \
		--set env.mixture_trap_weight=1,2,4 --run-dir sweeps/recipe-trap-weight --overwrite
	$(call keep_sweep,sweeps/recipe-trap-weight,studies/recipe/sweeps/trap-weight)

# Sweep 3: how far from an obstacle the proximity price starts (EnvParams.proximity_distance 0.5 m, the recipe;
# 0.75; 1.0), three fresh seeds each (training root 100), in one program, on the recipe as sweeps 1 and 2 left it.
RECIPE_AFTER_TRAP ?= --params-ema 0.99 --env-param mixture_trap_weight=4  # sweep 2 drew the trap four times as often
sweep-proximity:
	cd $(ROOT) && $(PY) -m jaxplan.sweep --preset mixture-pqn $(RECIPE_AFTER_TRAP) --seed 100 --num-seeds 3 \
		--set env.proximity_distance=0.5,0.75,1.0 --run-dir sweeps/recipe-proximity --overwrite
	$(call keep_sweep,sweeps/recipe-proximity,studies/recipe/sweeps/proximity)

# Sweep 4: how often the mixture draws the crowds (EnvParams.mixture_crowd_weight 1, the recipe; 2; 4 for
# circle_crossing and random against 1 for each other component), three fresh seeds each (training root 100), in one
# program, on the recipe as sweeps 1 to 3 left it.
sweep-crowd-weight:
	cd $(ROOT) && $(PY) -m jaxplan.sweep --preset mixture-pqn $(RECIPE_AFTER_TRAP) --seed 100 --num-seeds 3 \
		--set env.mixture_crowd_weight=1,2,4 --run-dir sweeps/recipe-crowd-weight --overwrite
	$(call keep_sweep,sweeps/recipe-crowd-weight,studies/recipe/sweeps/crowd-weight)

# keep_check: run folder $(1)'s config, validation check, metrics (with the per-scenario curves), plots and every
# member's parameters at the end (the last iterate, and the Polyak average that the check played where the run
# keeps one), copied to folder $(2).
keep_check = mkdir -p $(2)/params && $(PY) -m jaxplan.plot $(1) && \
	cp $(foreach f,config.json eval.json metrics.csv curves.png scenarios.png,$(1)/$(f)) $(2)/ && \
	last=$$(cd $(1)/params && ls *.msgpack | sort -n | tail -1) && test -n "$$last" && \
	cp $(1)/params/$$last* $(2)/params/ && \
	if [ -d $(1)/params_ema ]; then mkdir -p $(2)/params_ema && cp $(1)/params_ema/$$last* $(2)/params_ema/; fi || exit 1

# noisy_half: every member of run runs/$(1) against every tracked planner at medium on the first 200 validation
# episodes of every scenario (the noise study, results/$(1)), then the run and the study kept in studies/recipe/$(2).
noisy_half = $(PY) -m studies.sensing.noise_study --policy runs/$(1) --seed-index all --levels medium \
	--episodes 200 --out results/$(1) && $(call keep_check,runs/$(1),studies/recipe/$(2)) && \
	cp results/$(1)/results.json results/$(1)/results.md studies/recipe/$(2)/ || exit 1

# The bar (rule 4), on the recipe as the three sweeps left it (mixture-pqn, the average at 0.99, the trap drawn four
# times as often): five fresh seeds (training root 200, which no sweep used) in one program, timed; greedy on the
# first 200 validation episodes of every scenario, each episode's outcome kept for pairing with the planners.
check:
	cd $(ROOT) && $(PY) -m jaxplan.train --preset mixture-pqn $(RECIPE_AFTER_TRAP) --seed 200 --num-seeds 5 \
		--run-dir runs/recipe-check --overwrite
	$(call keep_check,runs/recipe-check,studies/recipe/check)

# The noisy half: the same recipe on its world's tracks under randomised sensing noise (configs/recipe-tracks.yaml),
# five fresh seeds in one program, then every member against every tracked planner at medium on the same 200
# validation episodes of every scenario.
check-noisy:
	cd $(ROOT) && $(PY) -m jaxplan.train --config studies/recipe/configs/recipe-tracks.yaml --seed 200 --num-seeds 5 \
		--run-dir runs/recipe-check-noisy --overwrite
	$(call noisy_half,recipe-check-noisy,check-noisy)

# Sweep 5: the recipe trained for 491,520 (the recipe), 983,040 and 1,966,080 env steps, three fresh seeds each
# (training root 100). The step count shapes the program, so each is its own program, the recipe's among them;
# --set at the recipe's own crowd weight makes each program take the env params as inputs, as sweeps 2 to 4 did.
ENV_STEPS ?= 491520 983040 1966080
sweep-env-steps:
	cd $(ROOT)
	for steps in $(ENV_STEPS); do
		$(PY) -m jaxplan.sweep --preset mixture-pqn $(RECIPE_AFTER_TRAP) --total-env-steps $$steps --seed 100 --num-seeds 3 \
			--set env.mixture_crowd_weight=1 --run-dir sweeps/recipe-env-steps-$$steps --overwrite
		$(call keep_sweep,sweeps/recipe-env-steps-$$steps,studies/recipe/sweeps/env-steps/$$steps)
	done

# The recipe as sweep 5 left it: four times the env steps (1,966,080 per seed).
RECIPE_STEPS ?= 1966080
RECIPE ?= $(RECIPE_AFTER_TRAP) --total-env-steps $(RECIPE_STEPS)

# The bar again (rule 4) on that recipe: five fresh seeds (training root 200, as the first check) in one program,
# timed, greedy on the first 200 validation episodes of every scenario; its members' parameters kept.
check-long:
	cd $(ROOT) && $(PY) -m jaxplan.train --preset mixture-pqn $(RECIPE) --seed 200 --num-seeds 5 \
		--run-dir runs/recipe-check-long --overwrite
	$(call keep_check,runs/recipe-check-long,studies/recipe/check-long)

# Its noisy half: the same recipe (four times the env steps) on its tracks under randomised noise, as check-noisy.
check-noisy-long:
	cd $(ROOT) && $(PY) -m jaxplan.train --config studies/recipe/configs/recipe-tracks.yaml --total-env-steps $(RECIPE_STEPS) \
		--seed 200 --num-seeds 5 --run-dir runs/recipe-check-noisy-long --overwrite
	$(call noisy_half,recipe-check-noisy-long,check-noisy-long)

# Sweep 6, no training: every member of the longer check played with its action replaced by a uniform one with the
# chance 0.02 (its training's epsilon floor) at each step, on the check's 200 validation episodes of every scenario.
play-noise:
	cd $(ROOT) && $(PY) -m studies.recipe.play_noise --run studies/recipe/check-long --epsilon 0.02 --episodes 200 \
		--out studies/recipe/play-noise
