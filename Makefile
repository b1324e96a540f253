# VRGrasp: the two commands of the README's Quickstart are `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install demo test test-all bench lint assets clean critic-weights critic-eval \
	critic-frozen grasp-prior critic-refined critic-generalist critic-generalist-cams \
	critic-generalist-mined critic-generalist-union critic-generalist-crop critic-select \
	rl-baselines grasp-benchmark rl-throughput rl-policies

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# The CPU build of torch first: a plain torch requirement would pull a CUDA build of several GB.
	$(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(PY) -m vrgrasp.cli demo

test: install
	$(PY) -m pytest -q

test-all: install
	$(PY) -m pytest -q -m "slow or not slow"

bench: install
	$(PY) benchmarks/env_throughput.py --out docs/benchmarks/env_throughput.json

lint: install
	$(VENV)/bin/ruff check .

# The shipped critics' recipe: the full dataset, both training stages, export, evaluation.
# Every step resumes where a killed run stopped (about 1.5 hours on 2 cores: 42 min of data,
# 11 min shape, 11 min baseline, 16 min geometry-aware, 6 min evaluation). The shipped
# geometry-aware critic fine-tunes the shape network (it beat the frozen one on the held-out
# training objects: 79.8 vs 78.7 % balanced validation accuracy).
VRG = $(VENV)/bin/vrgrasp
SHAPE_STEPS ?= 1500
BASELINE_STEPS ?= 12000
GA_STEPS ?= 4000
critic-weights: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) critic train-shape --data data/full --out runs/shape --steps $(SHAPE_STEPS)
	$(VRG) critic train-outcome --model baseline --data data/full --out runs/baseline \
		--steps $(BASELINE_STEPS)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \
		--fine-tune --data data/full --out runs/geometry-aware-finetune --steps $(GA_STEPS)
	$(VRG) critic export runs/baseline/best.pt --out critic/weights/baseline.pt
	$(VRG) critic export runs/geometry-aware-finetune/best.pt \
		--out critic/weights/geometry-aware.pt
	$(MAKE) critic-eval

# The ablation the README reports: the geometry-aware network with the shape network frozen.
critic-frozen: install
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape/checkpoint.pt \
		--data data/full --out runs/geometry-aware --steps 6000

critic-eval: install
	$(VRG) critic evaluate --data data/full --record --out docs
	$(VRG) critic check --record

# The planner-refined critic (critic/weights/geometry-aware-refined.pt): CEM with the shipped
# geometry-aware critic plans on 2 x 1,200 scenes of training objects (never the validation or
# novel ones), the simulator labels its 16 best poses per scene, and the critic is fine-tuned on
# them beside the dataset (about 40 minutes on 2 cores). Round 1 planned without the grasp
# prior, round 2 with it (the planner as shipped).
critic-refined: install
	$(VRG) agents mine --critic geometry-aware --prior-fraction 0 --seed 1 --scenes 1200 \
		--workers 2 --out data/mined/geometry-aware
	$(VRG) agents mine --critic geometry-aware --seed 2 --scenes 1200 --workers 2 \
		--out data/mined/geometry-aware-prior
	$(VRG) critic train-outcome --model geometry-aware --init geometry-aware --fine-tune \
		--extra-data data/mined/geometry-aware data/mined/geometry-aware-prior --data data/full \
		--out runs/geometry-aware-refined2 --steps 800 --lr 3e-4 --val-every 400 \
		--checkpoint-every 100
	$(VRG) critic export runs/geometry-aware-refined2/best.pt \
		--out critic/weights/geometry-aware-refined.pt --recipe '{"make": "make critic-refined"}'
	$(VRG) critic evaluate --critics geometry-aware-refined --data data/full --record \
		--out docs/refined
	$(VRG) critic check --critics geometry-aware-refined --record

# The generalist critic (critic/weights/generalist.pt; issue 13): the tableware data and the
# diverse data (data/full + data/diverse, about 75-82 min to generate on 2 cores), both training
# stages on their union (validation: the 7 tableware and 67 diverse-train validation objects,
# reported apart), one mining round with the planner as shipped (CEM with the grasp prior) on the
# tableware and diverse training objects (never the novel ones, Kuka's numbers ending in 0, the
# validation objects, or pybullet_data's duck, teddy and mug), a refinement on the mined scenes
# beside the data, and export under the name `generalist`. Every step resumes. Estimated on 2
# cores: 80 min data, 25 min shape, 35 min stage 2, 35 min mining, 10 min refinement and
# evaluation. Measured (December 2026, beside other jobs): shape 26 min, stage 2 (8000 steps)
# 52 min, diverse-test 22 min on one worker; the data's 80 min is estimated from full's 42-45 min
# and 5,198 of diverse's units taking 25.8 min on 2 workers. The shipped generalist.pt is stage 2's best.pt (step 7000), exported with
# the recipe's export and evaluate lines pointed at runs/generalist-stage2/best.pt: the session
# stopped before mining. A later session ran the mining round and the refinement from the
# shipped weights: CEM over the refined critic held 271 of 302 validation episodes against stage
# 2's 275 (docs/benchmarks/refinement_validation_*.json), so stage 2's weights stay shipped
# and this target's last four lines would ship a weaker critic; choose on validation before
# exporting. Rerunning this target resumes at the first unfinished step; from a
# clean checkout (no data/ or runs/) that is the data, so the whole recipe runs (about 4 hours
# on 2 cores). Data made under other mesh libraries than pyproject.toml's pins is a different
# sample (a few labels of each unit flip): regenerate it after changing them.
GEN_DATA = data/full data/diverse
GEN_SHAPE_STEPS ?= 3000
# Seed 0's stage 1 on the union carved the whole grid away by step 30 (silhouette IoU 0 from
# then on, no recovery in 800 steps); seed 1 (and seed 0 at --lr 3e-4) recovered from the same
# early dip, as every run on data/full alone does. train-shape now warns of such a collapse.
GEN_SHAPE_SEED ?= 1
GEN_GA_STEPS ?= 8000
GEN_MINE_SCENES ?= 2400
critic-generalist: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse
	$(VRG) dataset generate --preset diverse-test --workers 2 --out data/diverse-test
	$(VRG) critic train-shape --data $(GEN_DATA) --out runs/shape-generalist \
		--steps $(GEN_SHAPE_STEPS) --seed $(GEN_SHAPE_SEED)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-generalist/checkpoint.pt \
		--fine-tune --data $(GEN_DATA) --out runs/generalist-stage2 --steps $(GEN_GA_STEPS)
	$(VRG) agents mine --critic runs/generalist-stage2/best.pt --splits train diverse-train \
		--seed 3 --scenes $(GEN_MINE_SCENES) --workers 2 --out data/mined/generalist
	$(VRG) critic train-outcome --model geometry-aware --init runs/generalist-stage2/best.pt \
		--fine-tune --extra-data data/mined/generalist --data $(GEN_DATA) \
		--out runs/generalist --steps 800 --lr 3e-4 --val-every 400 --checkpoint-every 100
	$(VRG) critic export runs/generalist/best.pt --out critic/weights/generalist.pt \
		--recipe '{"make": "make critic-generalist"}'
	$(VRG) critic evaluate --critics generalist --data data/full --diverse-data data/diverse-test \
		--record --out docs/generalist
	$(VRG) critic check --critics generalist --record

# Camera randomization for the generalist (issue 14), measured in December 2026 and not shipped:
# a 28-object subset of data/full's training objects (the 7 validation ones and 3 more per
# category, all five styles) and its reshoot under random cameras (distance 0.3-1.0 m, fov
# 30-80, aim height 5-15 cm, aim up to 3 cm off), then 800-step fine-tunes of the shipped
# generalist on the clean views alone (the control, runs/generalist-tw) and on clean and
# reshot views (runs/generalist-cams); then with replay of a 183-object subset of the diverse
# objects (every 10th diverse-train object and the 67 validation ones) and reshoots that keep
# the trained aim height (runs/generalist-cams-replay). None passed runs/select/RULE.md's rule
# (the README's "Other cameras" gives the figures); about 45 minutes on 2 cores.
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
# selection rule of the README's "Training under camera randomization" ("What the numbers say"
# gives the figures); about 35 minutes on 2 cores after the subsets, and 65 more for the rest.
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
# (stage 2: 275 / 1,413), so the selection rule kept stage 2 (`make critic-select
# CRITIC=runs/generalist-union/best.pt NAME=union`; the README's "What the numbers say").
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
# fewer collisions (`docs/benchmarks/crop_*.json`). 45 minutes on 2 cores.
critic-generalist-crop: install
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-generalist/checkpoint.pt \
		--fine-tune --data $(GEN_DATA) --out runs/generalist-crop --steps $(GEN_GA_STEPS) \
		--crop-side-margin 0.013

# The generalist's selection rule for a candidate critic (benchmarks/selection_rule.py):
# `make critic-select CRITIC=runs/<run>/best.pt NAME=<name>` measures it as the rule says (CEM
# on the 302 validation episodes at the default camera; the grid's cameras on the validation
# and diverse-validation objects, 1,512 episodes at the non-default ones), three jobs at once
# on one thread each (about 5 minutes on 2 cores), writes the JSONs to runs/select/ and prints
# whether the candidate replaces the shipped generalist. CRITIC may be an ensemble, critics joined
# by '+' (agents.planners.build_scorer). PAIRED=1 also judges it by the paired rule against stage
# 2's committed per-episode records ($(PAIRED_WITH)_*.json, benchmarks/selection_rule.py).
# CEM='{"robust_quantile": 0.25}' changes the planner's knobs in all three (their --cem).
SELECT = runs/select
PAIRED_WITH = docs/benchmarks/paired_stage2
CEM_ARG = $(if $(CEM),--cem '$(CEM)')
critic-select: install
	@test -n "$(CRITIC)" -a -n "$(NAME)" || \
		{ echo "usage: make critic-select CRITIC=<critic .pt or name> NAME=<name>"; exit 2; }
	mkdir -p $(SELECT)
	export OMP_NUM_THREADS=1; \
	$(PY) benchmarks/proposal_ablation.py --critic $(CRITIC) --sets validation \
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
	$(PY) benchmarks/selection_rule.py --validation $(SELECT)/validation_$(NAME).json \
		--grids $(SELECT)/grid_validation_$(NAME).json \
		$(SELECT)/grid_diverse-validation_$(NAME).json --out $(SELECT)/rule_$(NAME).json \
		$(if $(PAIRED),--baseline-validation $(PAIRED_WITH)_validation.json \
		--baseline-grids $(PAIRED_WITH)_grid_validation.json \
		$(PAIRED_WITH)_grid_diverse-validation.json)

# The planners' grasp prior (agents/data/grasp_prior.npz) from data/full's training objects.
grasp-prior: install
	$(VRG) agents prior --data data/full

# The RL baselines the grasp-success table reports, at its stated budgets (each resumes; about
# 1.5 hours on one core in all), then the benchmark itself (about 15 minutes).
RL = $(VRG) rl train --vec dummy --n-envs 1 --resume --quiet
rl-baselines: install
	$(RL) --algo ppo --reward sim --steps 30000 --out runs/rl/ppo-sim
	$(RL) --algo ppo --reward critic --steps 30000 --out runs/rl/ppo-critic
	$(RL) --algo sac --reward sim --steps 5000 --out runs/rl/sac-sim
	$(RL) --algo sac --reward critic --steps 5000 --out runs/rl/sac-critic

grasp-benchmark: rl-baselines
	$(PY) benchmarks/grasp_success.py --out docs \
		--rl runs/rl/ppo-sim runs/rl/ppo-critic runs/rl/sac-sim runs/rl/sac-critic
	$(PY) benchmarks/reward_throughput.py --out docs/benchmarks/reward_throughput.json

# The shipped RL policies and docs/rl.md's learning curves: QT-Opt in the object-centric design
# (3 seeds; seed 0 to 20,000 episodes for its curve), in the top-down design and on the
# critic's reward; PPO with the height map to 100,000 episodes (3 seeds); PPO on the full
# observation from scratch and through the critic's encoder (10,000, then resumed to 50,000);
# then the curves, shipping (QT-Opt: the best object-centric seed at 10,000 episodes on the
# curves' seed-0 episodes, seed 2 here; PPO: the best seed on the benchmark's 252, seed 2 here)
# and the benchmark's rows (about 5 hours on 2 cores one after another). The session that made them
# ran seeds 1 and 2 and the top-down run with --steps 20000 and stopped each after its
# 10,000-episode checkpoint and shipped that checkpoint (vrgrasp rl ship --model); nothing in
# QT-Opt depends on the total, so --steps 10000 should give the same weights (not checked).
QT = $(VRG) rl train --algo qtopt --observation heightmap --checkpoint-every 2000 --quiet
OC = runs/rl/qtopt-object-centric
PPO_OC = $(VRG) rl train --algo ppo --design object-centric --quiet
PPO_HM = runs/rl/ppo-object-centric-heightmap
PPO_CE = runs/rl/ppo-object-centric-full-critic-encoder-s0
rl-policies: install
	$(QT) --design object-centric --steps 20000 --seed 0 --out $(OC)-s0
	$(QT) --design object-centric --steps 10000 --seed 1 --out $(OC)-s1
	$(QT) --design object-centric --steps 10000 --seed 2 --out $(OC)-s2
	$(QT) --design top-down --steps 10000 --seed 0 --out runs/rl/qtopt-top-down-s0
	$(QT) --design object-centric --steps 10000 --reward critic --critic geometry-aware-refined \
		--out runs/rl/qtopt-critic-object-centric-s0
	for seed in 0 1 2; do \
		$(PPO_OC) --observation heightmap --steps 100000 --checkpoint-every 10000 \
			--seed $$seed --out $(PPO_HM)-s$$seed || exit 1; \
	done
	$(PPO_OC) --observation full --steps 10000 --checkpoint-every 5000 \
		--out runs/rl/ppo-object-centric-full-s0
	$(PPO_OC) --observation full --features critic-encoder --steps 10000 --checkpoint-every 5000 \
		--out $(PPO_CE)
	$(PPO_OC) --observation full --features critic-encoder --steps 50000 --checkpoint-every 5000 \
		--out $(PPO_CE) --resume
	$(PY) benchmarks/rl_learning_curves.py --runs $(OC)-s0 $(OC)-s1 $(OC)-s2 \
		runs/rl/qtopt-top-down-s0 runs/rl/qtopt-critic-object-centric-s0 \
		$(PPO_HM)-s0 $(PPO_HM)-s1 $(PPO_HM)-s2 runs/rl/ppo-object-centric-full-s0 $(PPO_CE) \
		--budget qtopt=10000 \
		--out docs/benchmarks/rl_learning_curves.json --plot docs/images/rl_learning_curves.png
	$(VRG) rl ship $(OC)-s2 --name qtopt-object-centric
	$(VRG) rl ship runs/rl/qtopt-top-down-s0 --name qtopt-top-down
	$(VRG) rl ship $(PPO_HM)-s2 --name ppo-object-centric
	$(PY) benchmarks/grasp_success.py --methods --rl qtopt-object-centric qtopt-top-down \
		ppo-object-centric --update --out docs

# Episodes per second of RL's vector envs: each design, both rewards (the critic per env and
# batched), SB3's and Gymnasium's async vector envs, 1 and 2 workers (about 10 minutes).
rl-throughput: install
	$(PY) benchmarks/rl_throughput.py --out docs/benchmarks/rl_throughput.json

assets: install
	$(PY) -m vrgrasp.cli assets build

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
