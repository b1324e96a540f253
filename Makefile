# VRGrasp: the two commands of the README's Quickstart are `make demo` and `make test`.
# The studies (candidates measured and not shipped, ablations, the selection rule) have their
# own targets: `make -C experiments help` (experiments/README.md is their index).
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: install demo test test-all bench lint docs assets clean critic-weights critic-eval \
	critic-frozen grasp-prior critic-refined critic-generalist critic-generalist-eval \
	rl-baselines grasp-benchmark rl-throughput rl-policies vgn-weights rl-clutter \
	rl-clutter-qtopt

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	# The CPU build of torch first: a plain torch requirement would pull a CUDA build of several GB.
	$(PY) -m pip install "torch==2.13.0"
	$(PY) -m pip install -e ".[dev,docs]"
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

# The docs site (mkdocs.yml, docs/) into site/; --strict fails on a broken link or reference.
docs: install
	$(VENV)/bin/mkdocs build --strict --site-dir site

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

# The generalist critic, critic.RECOMMENDED (critic/weights/generalist.pt), as it shipped: the
# tableware and diverse data (data/full + data/diverse), stage 1 and stage 2 on their union
# (validation: the 7 tableware and 67 diverse-train validation objects), stage 2's best.pt
# (step 7000 of 8000, by balanced validation accuracy) exported to runs/generalist-stage2/export.pt
# and checked against the shipped card (critic/weights/generalist.json). `vrgrasp critic check`
# only measures the accuracy on the small deterministic check set (and --record writes it into
# the export's card); the line after it compares: the same training-data digest, the same
# check-set digest, and either identical weights (sha256) or a check-set accuracy within
# CHECK_TOLERANCE points of the card's (a tolerance chosen, not measured: no second retrain has
# been compared yet). Nothing under critic/weights/ is overwritten: to ship the reproduction,
# `vrgrasp critic export runs/generalist-stage2/best.pt --out critic/weights/generalist.pt`,
# then `make critic-generalist-eval`. Every step resumes where a killed run stopped; from a clean
# checkout about 3 hours on 2 cores (data about 80 min, stage 1 26 min, stage 2 52 min, the
# check a few minutes). Data made under other mesh libraries than pyproject.toml's pins is a
# different sample (a few labels of each unit flip): regenerate it after changing them.
GEN_DATA = data/full data/diverse
GEN_SHAPE_STEPS ?= 3000
# Stage 1 on the union with seed 0 collapsed (the grid carved away by step 30); seed 1 did not.
GEN_SHAPE_SEED ?= 1
GEN_GA_STEPS ?= 8000
GEN_EXPORT = runs/generalist-stage2/export.pt
CHECK_TOLERANCE ?= 1.0
critic-generalist: install
	$(VRG) dataset generate --preset full --workers 2 --out data/full
	$(VRG) dataset generate --preset diverse --workers 2 --out data/diverse
	$(VRG) critic train-shape --data $(GEN_DATA) --out runs/shape-generalist \
		--steps $(GEN_SHAPE_STEPS) --seed $(GEN_SHAPE_SEED)
	$(VRG) critic train-outcome --model geometry-aware --shape runs/shape-generalist/checkpoint.pt \
		--fine-tune --data $(GEN_DATA) --out runs/generalist-stage2 --steps $(GEN_GA_STEPS)
	$(VRG) critic export runs/generalist-stage2/best.pt --out $(GEN_EXPORT) \
		--recipe '{"make": "make critic-generalist", "stage": "stage 2 (best.pt)"}'
	$(VRG) critic check --critics $(GEN_EXPORT) --record
	$(PY) -c "$$CHECK_AGAINST_CARD" $(GEN_EXPORT) critic/weights/generalist.pt $(CHECK_TOLERANCE)

# Compares an export's card with a shipped card (argv: export .pt, shipped .pt, tolerance).
define CHECK_AGAINST_CARD
import sys
from critic.api import read_card
new, old, tolerance = read_card(sys.argv[1]), read_card(sys.argv[2]), float(sys.argv[3])
mine, card = new['metrics']['check'], old['metrics']['check']
same = new['sha256'] == old['sha256']
gap = mine['accuracy'] - card['accuracy']
problems = [
    f'{what}: {a[:12]} against {b[:12]}'
    for what, a, b in (
        ('training-data digest', new['data_digest'], old['data_digest']),
        ('check-set digest', mine['digest'], card['digest']),
    )
    if a != b
]
if not same and abs(gap) > tolerance:
    problems.append(f'check-set accuracy off by {gap:+.2f} points (tolerance {tolerance:g})')
held = f'holds {mine["accuracy"]:.2f} % (card {card["accuracy"]:.2f} %)'
print(sys.argv[1], 'is identical' if same else held, 'on the check set')
if problems:
    sys.exit(f'{sys.argv[1]} does not reproduce {sys.argv[2]}: ' + '; '.join(problems))
endef
export CHECK_AGAINST_CARD

# The VGN peer (agents/data/vgn.pt, its card agents/data/vgn.json), as it shipped: the clutter
# dataset (about 76 min on 2 workers), VGN_STEPS steps under DepthNoise() (43 min on one core;
# resumable), its threshold chosen on validation rounds (experiments/clutter_stop.py, 3 min),
# then the export with that threshold (the card records the data digest and the study).
VGN_RUN = runs/vgn
VGN_STEPS ?= 2000
VGN_STOP = experiments/records/clutter_stop_vgn.json
vgn-weights: install
	$(VRG) dataset generate --preset clutter --workers 2 --out data/clutter
	$(VRG) vgn train --data data/clutter --out $(VGN_RUN) --steps $(VGN_STEPS) --quiet
	$(PY) experiments/clutter_stop.py --method vgn --vgn $(VGN_RUN) --rounds 20 --out $(VGN_STOP)
	$(VRG) vgn export --run $(VGN_RUN) --data data/clutter --threshold-record $(VGN_STOP) \
		--threshold $$($(PY) -c "import json; print(json.load(open('$(VGN_STOP)'))['chosen'])") \
		--out agents/data/vgn.pt

# The shipped generalist's tables (docs/generalist/, its card's metrics): the novel tableware and
# the diverse-test objects (data/diverse-test, about 22 min to generate on one worker).
critic-generalist-eval: install
	$(VRG) dataset generate --preset diverse-test --workers 2 --out data/diverse-test
	$(VRG) critic evaluate --critics generalist --data data/full --diverse-data data/diverse-test \
		--record --out docs/generalist
	$(VRG) critic check --critics generalist --record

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

# PPO in clutter rounds (agents/rl/policies/ppo-clutter, docs/rl_results.md's clutter section):
# three seeds fine-tuned from ppo-object-centric in the clutter design on the training objects,
# each on one core in a DummyVecEnv, to 8,000 steps and then resumed to RL_CLUTTER_STEPS (as the
# shipped runs were: three side by side on 2 cores, about 25 minutes for each 8,000 steps);
# their curves on the validation rounds beside CEM's and VGN's; the seed with the best last
# point (GSR + DR) shipped, carded on its own rounds; then its benchmark rows.
RL_CLUTTER = $(VRG) rl train --algo ppo --design clutter-object-centric --observation heightmap \
	--init ppo-object-centric --split training --n-envs 1 --vec dummy --checkpoint-every 1000 \
	--resume --quiet
RL_CLUTTER_STEPS ?= 16000
RL_CLUTTER_RUNS = runs/rl/ppo-clutter-s0 runs/rl/ppo-clutter-s1 runs/rl/ppo-clutter-s2
rl-clutter: install
	for seed in 0 1 2; do \
		OMP_NUM_THREADS=1 $(RL_CLUTTER) --steps 8000 --seed $$seed \
			--out runs/rl/ppo-clutter-s$$seed & \
	done; wait
	for seed in 0 1 2; do \
		OMP_NUM_THREADS=1 $(RL_CLUTTER) --steps $(RL_CLUTTER_STEPS) --seed $$seed \
			--out runs/rl/ppo-clutter-s$$seed & \
	done; wait
	$(CLUTTER_CURVES) --runs $(RL_CLUTTER_RUNS)
	$(call ship_clutter_policy,ppo-clutter)

# The clutter learning curves (the runs follow) and the shipping of a curves report's best run.
CLUTTER_CURVES = $(PY) benchmarks/clutter_learning_curves.py --workers 2 --every 4000 \
	--policy-line qtopt-object-centric --out docs/benchmarks/clutter_learning_curves.json \
	--plot docs/images/clutter_learning_curves.png
# $(call ship_clutter_policy,NAME): ships the best of the report's runs named NAME-* as NAME
# (BEST_CLUTTER_RUN), then plays its clutter benchmark rows and redraws the results page.
define ship_clutter_policy
	$(VRG) rl ship $$($(PY) -c "$$BEST_CLUTTER_RUN" docs/benchmarks/clutter_learning_curves.json \
		$(1)) --name $(1) --notes "the seed with the best GSR + DR at its last validation point"
	$(PY) benchmarks/clutter.py --methods $(1) --from-report docs/benchmarks/clutter.json \
		--workers 2
	$(PY) benchmarks/clutter.py --collect --out docs --pictures
endef

# QT-Opt in clutter rounds, as rl-clutter: three seeds fine-tuned from qtopt-object-centric
# with agents.rl's QT-Opt settings unchanged (1,000 uniform warm-up attempts, lr 1e-3, a
# 30,000-attempt buffer that keeps every attempt, CEM 64 x 3), RL_CLUTTER_STEPS attempts a seed
# (PPO's budget), fixed on 2026-12-22 before the runs; the curves redrawn with PPO's runs (theirs
# are cached); the QT-Opt seed with the best last point (GSR + DR) shipped as qtopt-clutter.
RL_CLUTTER_QTOPT = $(VRG) rl train --algo qtopt --design clutter-object-centric \
	--observation heightmap --init qtopt-object-centric --split training --n-envs 1 --vec dummy \
	--checkpoint-every 1000 --resume --quiet
QTOPT_CLUTTER_RUNS = runs/rl/qtopt-clutter-s0 runs/rl/qtopt-clutter-s1 runs/rl/qtopt-clutter-s2
rl-clutter-qtopt: install
	for seed in 0 1 2; do \
		OMP_NUM_THREADS=1 $(RL_CLUTTER_QTOPT) --steps $(RL_CLUTTER_STEPS) --seed $$seed \
			--out runs/rl/qtopt-clutter-s$$seed & \
	done; wait
	$(CLUTTER_CURVES) --runs $(RL_CLUTTER_RUNS) $(QTOPT_CLUTTER_RUNS)
	$(call ship_clutter_policy,qtopt-clutter)

# The run folder of the best last validation point (GSR + DR) in a clutter curves report, of the
# runs whose names start with argv[2] when given (the lowest seed of equals).
define BEST_CLUTTER_RUN
import json, sys
runs = json.load(open(sys.argv[1]))['runs']
runs = {n: r for n, r in runs.items() if n.startswith(sys.argv[2] if len(sys.argv) > 2 else '')}
name = max(sorted(runs), key=lambda n: runs[n]['curve'][-1]['gsr'] + runs[n]['curve'][-1]['dr'])
print('runs/rl/' + name)
endef
export BEST_CLUTTER_RUN

# Episodes per second of RL's vector envs: each design, both rewards (the critic per env and
# batched), SB3's and Gymnasium's async vector envs, 1 and 2 workers (about 10 minutes).
rl-throughput: install
	$(PY) benchmarks/rl_throughput.py --out docs/benchmarks/rl_throughput.json

assets: install
	$(PY) -m vrgrasp.cli assets build

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
