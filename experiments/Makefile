# The studies' make targets: candidates measured and not shipped, and the selection rule that
# judged them (README.md here is the index: question, rule, result, verdict, command).
#
#     make -C experiments help
#     make -C experiments critic-select CRITIC=runs/<run>/best.pt NAME=<name> [PAIRED=1]
#
# Every recipe runs from the repository root (`..` from here: this file re-invokes itself there),
# so its paths (data/, runs/, experiments/records/) read as in the root Makefile, and it uses the
# root's virtualenv (`make install` there). The shared recipe variables repeat the root
# Makefile's (GEN_*); keep them equal.

ifeq ($(wildcard experiments/Makefile),)
# Not at the repository root: run the same target there, with the same variables.
.DEFAULT_GOAL := help
%:
	@$(MAKE) --no-print-directory -C .. -f experiments/Makefile $@
help:
	@$(MAKE) --no-print-directory -C .. -f experiments/Makefile help
.PHONY: help
else

VENV ?= .venv
PY = $(VENV)/bin/python
VRG = $(VENV)/bin/vrgrasp
GEN_DATA = data/full data/diverse
GEN_SHAPE_STEPS ?= 3000
GEN_SHAPE_SEED ?= 1
GEN_GA_STEPS ?= 8000
GEN_MINE_SCENES ?= 2400

.DEFAULT_GOAL := help
.PHONY: help install critic-generalist-refined critic-generalist-cams critic-generalist-mined \
	critic-generalist-union critic-generalist-crop critic-select critic-clutter critic-all

help:
	@echo "make -C experiments <target>; README.md in experiments/ says what each study found"
	@echo "  critic-generalist-refined  the generalist's mining round and refinement (lost)"
	@echo "  critic-generalist-cams     camera-randomized fine-tunes of the generalist (lost)"
	@echo "  critic-generalist-mined    a second mining round and its fine-tunes (lost)"
	@echo "  critic-generalist-union    both stages retrained with the mined rounds (lost)"
	@echo "  critic-generalist-crop     stage 2 with a local crop twice as wide (lost)"
	@echo "  critic-clutter             the generalist fine-tuned on the clutter data, judged in clutter (lost)"
	@echo "  critic-all                 both stages from the start on every dataset, under DepthNoise()"
	@echo "  critic-select CRITIC=<.pt or name> NAME=<name> [PAIRED=1] [CEM='{...}']"
	@echo "                             the selection rule's three measurements and its verdict"

install:
	$(MAKE) -f Makefile install

# The generalist recipe's last steps as first written (issue 13), measured on 2026-12-19 and not
# shipped: one mining round with the planner as shipped (CEM with the grasp prior) over stage 2
# on the tableware and diverse training objects (never the novel ones, Kuka's numbers ending in
# 0, the validation objects, or pybullet_data's duck, teddy and mug), then an 800-step
# refinement on the mined scenes beside the data. CEM over it held 271 of the 302 validation
# episodes against stage 2's 275 (experiments/records/refinement_validation_*.json), so stage 2
# shipped. Needs the root's `make critic-generalist` first (runs/generalist-stage2/best.pt).
# Estimated on 2 cores: 35 min mining, 10 min refinement. Exports beside the run, never over
# critic/weights/.
critic-generalist-refined: install
	$(VRG) agents mine --critic runs/generalist-stage2/best.pt --splits train diverse-train \
		--seed 3 --scenes $(GEN_MINE_SCENES) --workers 2 --out data/mined/generalist
	$(VRG) critic train-outcome --model geometry-aware --init runs/generalist-stage2/best.pt \
		--fine-tune --extra-data data/mined/generalist --data $(GEN_DATA) \
		--out runs/generalist --steps 800 --lr 3e-4 --val-every 400 --checkpoint-every 100
	$(VRG) critic export runs/generalist/best.pt --out runs/generalist/export/generalist.pt \
		--recipe '{"make": "make -C experiments critic-generalist-refined"}'

# Camera randomization for the generalist (issue 14), measured in December 2026 and not shipped:
# a 28-object subset of data/full's training objects (the 7 validation ones and 3 more per
# category, all five styles) and its reshoot under random cameras (distance 0.3-1.0 m, fov
# 30-80, aim height 5-15 cm, aim up to 3 cm off), then 800-step fine-tunes of the shipped
# generalist on the clean views alone (the control, runs/generalist-tw) and on clean and
# reshot views (runs/generalist-cams); then with replay of a 183-object subset of the diverse
# objects (every 10th diverse-train object and the 67 validation ones) and reshoots that keep
# the trained aim height (runs/generalist-cams-replay). None passed the selection rule
# (README.md here, "Camera randomization", gives the figures); about 45 minutes on 2 cores.
CAMS_OBJECTS = bottle_00 bowl_00 cup_01 plate_01 mug_00 sugarbowl_00 teapot_00 \
	bottle_02 bottle_07 bottle_13 bowl_02 bowl_07 bowl_13 cup_04 cup_09 cup_13 \
	plate_04 plate_09 plate_13 mug_03 mug_08 mug_12 sugarbowl_03 sugarbowl_08 sugarbowl_13 \
	teapot_02 teapot_06 teapot_11
# every 10th diverse-train object (name order) and the 67 diverse validation objects
CAMS_DIVERSE = $(shell $(PY) -c "from grasp_env.objects import DIVERSE_VALIDATION_OBJECTS as V, list_objects as L; o = [n for n in L(split='diverse-train') if n not in V]; print(*sorted(set(sorted(o)[::10]) | set(V)))")
CAMS_TUNE = --model geometry-aware --init generalist --fine-tune --allow-incomplete --steps 800 \
	--lr 1e-4 --val-every 400 --checkpoint-every 100
CAMS_AIMED = --target-height 0.09 0.09 --aim-offset 0.01 --workers 2 --allow-incomplete
critic-generalist-cams: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full --objects $(CAMS_OBJECTS)
	$(VRG) dataset reshoot data/full --out data/full-cams --aim-offset 0.03 --workers 2 \
		--allow-incomplete
	OMP_NUM_THREADS=1 $(VRG) critic train-outcome $(CAMS_TUNE) --data data/full \
		--out runs/generalist-tw
	OMP_NUM_THREADS=1 $(VRG) critic train-outcome $(CAMS_TUNE) --data data/full data/full-cams \
		--out runs/generalist-cams
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse --objects $(CAMS_DIVERSE)
	$(VRG) dataset reshoot data/full --out data/full-cams-aimed $(CAMS_AIMED)
	$(VRG) dataset reshoot data/diverse --out data/diverse-cams-aimed $(CAMS_AIMED)
	$(VRG) critic train-outcome $(CAMS_TUNE) --data data/full data/diverse data/full-cams-aimed \
		data/diverse-cams-aimed --out runs/generalist-cams-replay

# A second mining round for the generalist (issue 13), measured in December 2026 and not shipped:
# CEM with the shipped generalist (the planner as shipped, the default camera) on 2 x 2,400 new
# episodes of the tableware and diverse training objects (seeds 7 and 8; each round 20-25
# minutes on one worker beside other jobs, 88.9 / 88.8 % of the chosen poses held), then
# 800-step fine-tunes of the shipped generalist at lr 1e-4 replaying the data/full and
# data/diverse subsets above: a quarter of each batch from the first round
# (runs/generalist-mined-a), or half from both (runs/generalist-mined-b); then the first again
# on the whole of data/full and data/diverse (runs/generalist-mined-full). None passed the
# selection rule (README.md here, "A second mining round", gives the figures); about 35
# minutes on 2 cores after the subsets, and 65 more for the rest.
MINE_TUNE = --model geometry-aware --init generalist --fine-tune --allow-incomplete --steps 800 \
	--lr 1e-4 --val-every 400 --checkpoint-every 100 --data data/full data/diverse
MINE_R2 = $(VRG) agents mine --critic generalist --splits train diverse-train --scenes 2400 \
	--workers 2
critic-generalist-mined: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full --objects $(CAMS_OBJECTS)
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse --objects $(CAMS_DIVERSE)
	$(MINE_R2) --seed 7 --out data/mined/generalist-r2
	$(MINE_R2) --seed 8 --out data/mined/generalist-r3
	OMP_NUM_THREADS=1 $(VRG) critic train-outcome $(MINE_TUNE) \
		--extra-data data/mined/generalist-r2 --extra-fraction 0.25 --out runs/generalist-mined-a
	OMP_NUM_THREADS=1 $(VRG) critic train-outcome $(MINE_TUNE) \
		--extra-data data/mined/generalist-r2 data/mined/generalist-r3 --extra-fraction 0.5 \
		--out runs/generalist-mined-b
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse
	$(VRG) critic train-outcome $(filter-out --allow-incomplete,$(MINE_TUNE)) \
		--extra-data data/mined/generalist-r2 --extra-fraction 0.25 --out runs/generalist-mined-full

# Both stages retrained with the two mined rounds in them (issue 13), measured in December 2026
# and not shipped: stage 1 as critic-generalist's, then stage 2 on critic-generalist's tableware
# and diverse data with a quarter of each batch from data/mined/generalist-r2 and -r3
# (critic-generalist-mined makes them), from its own stage 1, not from the shipped weights. Its
# best.pt (step 7000) held 277 of the 302 validation episodes and 1,408 of the grid's 1,512
# (stage 2: 275 / 1,413), so the selection rule kept stage 2 (`make -C experiments
# critic-select CRITIC=runs/generalist-union/best.pt NAME=union`; README.md here).
# Measured on 2 idle cores: stage 1 21 min, stage 2 (8000 steps) 38 min.
critic-generalist-union: install
	$(VRG) critic train-shape --data $(GEN_DATA) --out runs/shape-generalist \
		--steps $(GEN_SHAPE_STEPS) --seed $(GEN_SHAPE_SEED)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-generalist/checkpoint.pt \
		--fine-tune --data $(GEN_DATA) --extra-data data/mined/generalist-r2 \
		data/mined/generalist-r3 --extra-fraction 0.25 --out runs/generalist-union \
		--steps $(GEN_GA_STEPS)

# Stage 2 with a wider local crop (issue 13), measured in December 2026 and not shipped:
# critic-generalist's stage 2 on the stage 1 above, the crop 48 mm across the fingers instead of
# 24 (the palm is 30 mm wide; the same 4 x 8 x 6 samples, so plans cost the same). Its best.pt
# (step 7000; validation balanced accuracy 84.9 % against stage 2's 84.3 %) held 270 of the 302
# validation episodes and 1,415 of the grid's 1,512 (stage 2: 275 / 1,413): no pass, and no
# fewer collisions (`experiments/records/crop_*.json`). 45 minutes on 2 cores.
critic-generalist-crop: install
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-generalist/checkpoint.pt \
		--fine-tune --data $(GEN_DATA) --out runs/generalist-crop --steps $(GEN_GA_STEPS) \
		--crop-side-margin 0.013

# The generalist's selection rule for a candidate critic (experiments/selection_rule.py):
# `make -C experiments critic-select CRITIC=runs/<run>/best.pt NAME=<name>` measures it as the rule says (CEM
# on the 302 validation episodes at the default camera; the grid's cameras on the validation
# and diverse-validation objects, 1,512 episodes at the non-default ones), three jobs at once
# on one thread each (about 5 minutes on 2 cores), writes the JSONs to runs/select/ and prints
# whether the candidate replaces the shipped generalist. CRITIC may be an ensemble, critics joined
# by '+' (agents.planners.build_scorer). PAIRED=1 also judges it by the paired rule against stage
# 2's committed per-episode records ($(PAIRED_WITH)_*.json, experiments/selection_rule.py).
# CEM='{"robust_quantile": 0.25}' changes the planner's knobs in all three (their --cem).
SELECT = runs/select
PAIRED_WITH = experiments/records/paired_stage2
CEM_ARG = $(if $(CEM),--cem '$(CEM)')
critic-select: install
	@test -n "$(CRITIC)" -a -n "$(NAME)" || \
		{ echo "usage: make -C experiments critic-select CRITIC=<critic .pt or name> NAME=<name>"; exit 2; }
	mkdir -p $(SELECT)
	export OMP_NUM_THREADS=1; \
	$(PY) experiments/proposal_ablation.py --critic $(CRITIC) --sets validation \
		diverse-validation --antipodal-weights 0 --proposals shipped --quiet $(CEM_ARG) \
		--out $(SELECT)/validation_$(NAME).json > $(SELECT)/validation_$(NAME).log 2>&1 & \
	jobs=$$!; \
	for set in validation diverse-validation; do \
		$(PY) benchmarks/camera_grid.py --planner cem:$(CRITIC) --aims view --objects $$set \
			--quiet $(CEM_ARG) --out $(SELECT)/grid_$${set}_$(NAME).json \
			> $(SELECT)/grid_$${set}_$(NAME).log 2>&1 & \
		jobs="$$jobs $$!"; \
	done; \
	for job in $$jobs; do wait $$job || { echo "a job failed: see $(SELECT)/*_$(NAME).log"; \
		exit 1; }; done
	$(PY) experiments/selection_rule.py --validation $(SELECT)/validation_$(NAME).json \
		--grids $(SELECT)/grid_validation_$(NAME).json \
		$(SELECT)/grid_diverse-validation_$(NAME).json --out $(SELECT)/rule_$(NAME).json \
		$(if $(PAIRED),--baseline-validation $(PAIRED_WITH)_validation.json \
		--baseline-grids $(PAIRED_WITH)_grid_validation.json \
		$(PAIRED_WITH)_grid_diverse-validation.json)

# The generalist fine-tuned on the clutter dataset alone (data/clutter, the root's
# `make vgn-weights` first step), under DepthNoise(), measured on 2026-12-22 and not shipped: over
# the 160 stop-free validation rounds of experiments/clutter_stop.py, paired with the generalist's
# record, DR 41 rounds won, 28 lost (one-sided p = 0.074; the rule fixed before asked p < 0.05).
# About 10 min of training and 4 min of rounds on one core.
critic-clutter: install
	$(VRG) dataset generate --preset clutter --workers 2 --out data/clutter
	$(VRG) critic train-outcome --model geometry-aware --init generalist --fine-tune \
		--data data/clutter --depth-noise default --out runs/critic-clutter --steps 1000 \
		--lr 3e-4 --val-every 250 --checkpoint-every 50 --quiet
	$(call judge_in_clutter,critic-clutter)

# $(call judge_in_clutter,RUN): experiments/clutter_stop.py's paired DR rule on runs/RUN/best.pt
# against the recommended critic's record of the validation rounds.
define judge_in_clutter
	OMP_NUM_THREADS=1 $(PY) experiments/clutter_stop.py --method cem-clutter \
		--critic runs/$(1)/best.pt \
		--paired-with experiments/records/clutter_stop_cem-clutter.json \
		--out experiments/records/clutter_stop_cem-clutter_$(1).json
endef

# The clutter critic by issue 28's recipe: both stages from the start on every dataset (the
# single-object data/full and data/diverse and the scenes of data/clutter, as their union), the
# generalist's steps and stage-1 seed, every input view of stage 1 and half of stage 2's under
# DepthNoise() (the clutter rounds and the single-object benchmark score clean and noisy frames
# alike; the earlier refinement that saw only noisy views lost clean validation episodes). Its
# rules, fixed on 2026-12-22 at 15:01 UTC before its run: it replaces the recommended critic in
# "cem-clutter" only by experiments/clutter_stop.py's paired DR rule (one-sided sign test over
# the 160 stop-free validation rounds, p < 0.05), and becomes critic.RECOMMENDED only if it then
# also passes `critic-select CRITIC=runs/critic-all/best.pt NAME=critic-all PAIRED=1`.
# About 4 hours on 2 cores from a clean checkout (single-object data 108 min on 2026-12-22: full
# 59, diverse 49; clutter data 76; stage 1 about 25 min, stage 2 about 52; rounds 4); every step
# resumes where a killed run stopped.
ALL_DATA = $(GEN_DATA) data/clutter
ALL_NOISE_SHARE ?= 0.5
critic-all: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse
	$(VRG) dataset generate --preset clutter --workers 2 --out data/clutter
	$(VRG) critic train-shape --data $(ALL_DATA) --out runs/shape-all --depth-noise default \
		--steps $(GEN_SHAPE_STEPS) --seed $(GEN_SHAPE_SEED)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-all/checkpoint.pt \
		--fine-tune --data $(ALL_DATA) --out runs/critic-all --steps $(GEN_GA_STEPS) \
		--depth-noise default --depth-noise-share $(ALL_NOISE_SHARE)
	$(call judge_in_clutter,critic-all)

endif
