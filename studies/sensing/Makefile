# The sensing study (README.md of this folder): every step as it ran, in order. Run each from this folder:
# `make STEP`. Test-split steps are logged in docs/test_split_log.jsonl before they start.
include ../common.mk

NOISE := $(PY) -m studies.sensing.noise_study
CONFIGS := studies/sensing/configs
RERUN := docs/runs/mixture-pqn-rerun
LEARNED_TRACKER := alpha=0.7,beta=0.3,gate=1.5,confirm_hits=2
TRACKS := docs/runs/mixture-pqn-tracks
TRACKS_MEDIUM := docs/runs/mixture-pqn-tracks-medium
TRACKS_FINETUNE := docs/runs/mixture-pqn-tracks-finetune
TRACKS_MORE := docs/runs/mixture-pqn-tracks-finetune-more
TRACKS_THIRD := docs/runs/mixture-pqn-tracks-finetune-third
TRACKS_LOOK := --policy $(TRACKS_FINETUNE) --seed-index ensemble
THIRD_LOOK := --policy $(TRACKS_THIRD) --seed-index chosen

.PHONY: tune-trackers train-sensing noise-study-validation noise-study train-mixture-pqn-rerun \
	noise-study-ensemble-validation noise-study-ensemble train-tracks noise-study-tracks-validation \
	train-tracks-medium noise-study-tracks-medium-validation train-tracks-finetune \
	noise-study-tracks-finetune-validation noise-study-tracks train-tracks-finetune-more \
	noise-study-tracks-finetune-more-validation noise-study-tracks-finetune-members train-tracks-finetune-third \
	noise-study-tracks-finetune-third-validation noise-study-tracks-third noise-study-tracks-third-confirm

# train_kept: config $(1) trained in three seeds into runs/$(1), its record and its final params (env step $(2))
# kept in docs/runs/$(1)/. validate_tracks: kept run $(1)'s ensemble and chosen member at `medium` on validation,
# into results/tracks-validation/$(2)<member>, copied to docs/ablations/tracks_training/.
train_kept = $(PY) -m jaxplan.train --config $(CONFIGS)/$(1).yaml --num-seeds 3 --run-dir runs/$(1) && \
	$(call record,$(1)) && mkdir -p docs/runs/$(1)/params && cp runs/$(1)/params/$(2).msgpack* docs/runs/$(1)/params/
keep_validation = for d in $(1); do $(call keep_study,results/tracks-validation/$$d,docs/ablations/tracks_training/$$d); \
	done
validate_tracks = for member in ensemble chosen; do $(NOISE) --policy $(1) --seed-index $$member \
	--levels medium --policy potential_field --out results/tracks-validation/$(2)$$member || exit 1; done && \
	$(call keep_validation,$(2)ensemble $(2)chosen)

# 1. Tracker gains on validation, one policy trained under noise, every method at every level.
tune-trackers:
	cd $(ROOT)
	$(PY) -m studies.sensing.tune_trackers

train-sensing:
	cd $(ROOT)
	$(PY) -m jaxplan.train --config $(CONFIGS)/mixture-pqn-sensing.yaml --num-seeds 3 --run-dir runs/mixture-pqn-sensing
	$(call record,mixture-pqn-sensing)

noise-study-validation:
	cd $(ROOT)
	$(NOISE) --policy runs/mixture-pqn-sensing --policy runs/mixture-pqn --tracks --out results/noise-validation

noise-study:
	cd $(ROOT)
	$(NOISE) --split test --policy runs/mixture-pqn-sensing --policy runs/mixture-pqn --tracks --out results/noise-test
	$(call keep_study,results/noise-test,docs/sensing,success_vs_noise.png)

# 2. The mixture-pqn recipe trained again (three new seeds, final params kept), read through its tracks at
# `medium` on validation: ensemble and chosen member, the tracker's defaults and a grid of gains.
train-mixture-pqn-rerun:
	cd $(ROOT)
	$(PY) -m jaxplan.train --preset mixture-pqn --num-seeds 3 --run-dir runs/mixture-pqn-rerun
	$(call record,mixture-pqn-rerun)
	mkdir -p $(RERUN)/params && cp runs/mixture-pqn-rerun/params/491520.msgpack* $(RERUN)/params/

noise-study-ensemble-validation:
	cd $(ROOT)
	$(NOISE) --policy $(RERUN) --seed-index ensemble --tracks --levels medium --out results/ensemble-validation/ensemble
	$(NOISE) --policy $(RERUN) --seed-index chosen --tracks --levels medium --policy potential_field \
		--out results/ensemble-validation/chosen
	$(PY) -m studies.sensing.tune_learned_tracker --policy $(RERUN) --seed-index ensemble \
		--out results/learned-tracker/ensemble.json
	$(PY) -m studies.sensing.tune_learned_tracker --policy $(RERUN) --seed-index chosen \
		--out results/learned-tracker/chosen.json

noise-study-ensemble:
	cd $(ROOT)
	$(NOISE) --split test --policy $(RERUN) --seed-index ensemble --tracks --tracker $(LEARNED_TRACKER) \
		--out results/noise-test-ensemble
	$(call keep_study,results/noise-test-ensemble,docs/sensing/ensemble,success_vs_noise.png)

# 3. The recipe trained on images of the tracks; on validation at `medium`, by the rule fixed before any candidate
# ran: the most scenarios on which the interval reaches every tracked planner's rate, ties to mean success.
train-tracks:
	cd $(ROOT)
	$(call train_kept,mixture-pqn-tracks,491520)

noise-study-tracks-validation:
	cd $(ROOT)
	$(NOISE) --policy $(TRACKS) --seed-index ensemble --levels medium --out results/tracks-validation/ensemble
	$(NOISE) --policy $(TRACKS) --seed-index chosen --levels medium --policy potential_field \
		--out results/tracks-validation/chosen
	$(NOISE) --policy $(RERUN) --seed-index ensemble --tracks --tracker $(LEARNED_TRACKER) --levels medium \
		--policy potential_field --out results/tracks-validation/previous
	$(call keep_validation,ensemble chosen previous)

# 4. The same on tracks with the noise drawn below `medium`, after the run above lost on validation.
train-tracks-medium:
	cd $(ROOT)
	$(call train_kept,mixture-pqn-tracks-medium,491520)

noise-study-tracks-medium-validation:
	cd $(ROOT)
	$(call validate_tracks,$(TRACKS_MEDIUM),medium-)

# 5. The rerun's members fine-tuned on the tracks (init_params), after both runs from scratch lost.
train-tracks-finetune:
	cd $(ROOT)
	$(call train_kept,mixture-pqn-tracks-finetune,245760)

noise-study-tracks-finetune-validation:
	cd $(ROOT)
	$(call validate_tracks,$(TRACKS_FINETUNE),finetune-)

# 6. The third look: the candidate the rule chose on validation, at every level on the test split.
noise-study-tracks:
	cd $(ROOT)
	$(NOISE) --split test $(TRACKS_LOOK) --out results/noise-test-tracks
	$(call keep_study,results/noise-test-tracks,docs/sensing/tracks,success_vs_noise.png)

# 7. The fine-tune continued for another budget, after its ensemble missed only the trap on validation.
train-tracks-finetune-more:
	cd $(ROOT)
	$(call train_kept,mixture-pqn-tracks-finetune-more,245760)

noise-study-tracks-finetune-more-validation:
	cd $(ROOT)
	$(call validate_tracks,$(TRACKS_MORE),finetune-more-)

# Why the fine-tune's ensemble stalls in the trap: each member alone there, at `medium` on validation.
noise-study-tracks-finetune-members:
	cd $(ROOT)
	for member in 0 1 2; do $(NOISE) --policy $(TRACKS_FINETUNE) --seed-index $$member \
		--scenarios trap --levels medium --policy vortex_field --out results/tracks-members/seed$$member || exit 1; \
		$(call keep_study,results/tracks-members/seed$$member,docs/ablations/tracks_members/seed$$member); done

# 8. A third budget from the continued fine-tune; from here on a candidate gets a test look only if it reaches every
# tracked planner on all seven scenarios on validation.
train-tracks-finetune-third:
	cd $(ROOT)
	$(call train_kept,mixture-pqn-tracks-finetune-third,245760)

noise-study-tracks-finetune-third-validation:
	cd $(ROOT)
	$(call validate_tracks,$(TRACKS_THIRD),finetune-third-)

# 9. The fourth look: the first candidate to reach every tracked planner on all seven scenarios on validation.
noise-study-tracks-third:
	cd $(ROOT)
	$(NOISE) --split test $(THIRD_LOOK) --out results/noise-test-third
	$(call keep_study,results/noise-test-third,docs/sensing/third,success_vs_noise.png)

# Its confirmation, declared before it ran: the policy and the planners at `medium` on 500 test episodes a scenario.
noise-study-tracks-third-confirm:
	cd $(ROOT)
	$(NOISE) --split test $(THIRD_LOOK) --levels medium --episodes 500 --out results/noise-test-third-confirm
	$(call keep_study,results/noise-test-third-confirm,docs/sensing/third/confirm)
