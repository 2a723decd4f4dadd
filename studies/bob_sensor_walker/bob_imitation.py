"""A sensor BSR controller for Bob that imitates the foot-placement walker: DAgger with a tree.

    python studies/bob_sensor_walker/bob_imitation.py --teacher studies/bob_sensor_walker/walkers/bob-state-walker-lag50ms.json --out runs/bob-imitation
    python studies/bob_sensor_walker/bob_imitation.py ... --rules 24 --iterations 8

The walker of studies/bob_sensor_walker/bob_feedback_walker.py balances Bob by foot placement, a continuous
function of his state; a sensor BSR controller is a bank of hyperrectangles over his filtered
senses, each with one posture. A regression tree over the senses is exactly such a bank: its
leaves are disjoint boxes that cover the sense space, each with a constant response. So:

1. **Record** the teacher walking the training scenarios (held-out-like pushes, another seed),
   reading the senses exactly as the sensor controller reads them (48 Hz, filtered, normalized),
   and its joint targets at each reading.
2. **Fit** a tree with ``--rules`` leaves (scikit-learn's CART) from senses to targets, and turn
   each leaf into a rule: its box (the splits on the path to it, [-1, 1] elsewhere) and the mean
   target of its samples.
3. **DAgger**: play the tree as the sensor controller, mixed with the teacher (the teacher's
   target with probability beta at each reading, falling to 0), label every sense point the
   student visits with what the teacher would do there, add them and fit again. Behaviour
   cloning alone learns only the teacher's own states; the student's mistakes take it elsewhere.

The seed (``seed.json``: the vector for ``BSR/BobBiped-v0`` with ``n_rules=--rules``) starts a
search (``bsr-gym train BSR/BobBiped-v0 --x0 runs/bob-imitation/seed.json --env-kwarg n_rules=24``).
The script ends by playing the best student alone on the held-out flat set (20 s).

    python studies/bob_sensor_walker/bob_imitation.py --teacher ... --student mlp --out runs/bob-imitation-mlp

    python studies/bob_sensor_walker/bob_imitation.py --teacher ... --student affine --out runs/bob-imitation-affine

``--student affine`` keeps the tree's boxes and fits each leaf's response by least squares: the
teacher's targets there as a posture plus a linear function of the senses about the box's centre
(``controller="sensor-affine"``, bsr_gym.controllers.sensor_affine; ridge-regularized, gains
within the genome's range). Its seed is a vector for ``BSR/BobBiped-v0`` with
``controller="sensor-affine"``.

``--student mlp`` is the control: the same DAgger with a 256x256 MLP of the same senses, read and
followed the same way, in place of the tree. It is not a BSR controller; it asks whether the senses
hold what the teacher needs (README.md: enough to stay up through the held-out pushes,
where the boxes fall; not yet its forward walk).
"""
from __future__ import annotations

import json
import pickle
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

import bob_feedback_walker as walker

import bsr_gym  # noqa: F401
from bsr_gym.controllers.genome import from_unit, to_unit
from bsr_gym.controllers.sensor_affine import GAIN_SCALE, SensorAffineBSR, SensorAffineRule
from bsr_gym.controllers.sensor_bsr import SensorBSR, SensorRule, steps_per_control
from bsr_gym.optimizers.run_folder import write_atomic
from bsr_gym.robustness import training_scenarios
from bsr_gym.scenarios import Ground, as_scenarios
from bsr_gym.cli.common import OneLineParser

RIDGE = 1e-2  # of the least-squares fit of a box's gains, per sample: a box's senses are often nearly collinear


def tree_rules(tree, n_senses: int, limits: np.ndarray, nodes: list[int] | None = None) -> list[SensorRule]:
    """One rule per leaf of a fitted regression tree over normalized senses (targets in unit form);
    ``nodes``, if given, receives each rule's leaf (the tree's node id, as ``tree.apply`` gives it)."""
    t = tree.tree_
    rules = []

    def leaf_boxes(node: int, low: np.ndarray, high: np.ndarray) -> None:
        if t.children_left[node] == -1:
            unit = np.clip(t.value[node][:, 0], -1.0, 1.0)
            rules.append(SensorRule(tuple(map(float, low)), tuple(map(float, high)),
                                    tuple(map(float, from_unit(unit, limits[:, 0], limits[:, 1])))))
            if nodes is not None:
                nodes.append(node)
            return
        f, threshold = t.feature[node], float(t.threshold[node])
        left_high = high.copy()
        left_high[f] = min(high[f], threshold)
        leaf_boxes(t.children_left[node], low, left_high)
        right_low = low.copy()
        right_low[f] = max(low[f], threshold)
        leaf_boxes(t.children_right[node], right_low, high)

    leaf_boxes(0, np.full(n_senses, -1.0), np.full(n_senses, 1.0))
    return rules


def affine_rules(tree, points: np.ndarray, labels: np.ndarray, limits: np.ndarray,
                 ridge: float = RIDGE) -> list[SensorAffineRule]:
    """The tree's boxes, each answering with the least-squares affine fit of the teacher's targets
    (radians) to the senses of its samples about the box's centre: the intercept is the posture at
    the centre (within the joints' limits), the slopes the gains (within +-GAIN_SCALE)."""
    nodes: list[int] = []
    boxes = tree_rules(tree, points.shape[1], limits, nodes)
    leaves = tree.apply(points)
    targets = from_unit(labels, limits[:, 0], limits[:, 1])
    rules = []
    for leaf, box in zip(nodes, boxes):
        inside = leaves == leaf
        centre = (np.array(box.low) + np.array(box.high)) / 2
        x = np.hstack([np.ones((inside.sum(), 1)), points[inside] - centre])
        penalty = ridge * inside.sum() * np.eye(x.shape[1])
        penalty[0, 0] = 0.0  # the posture itself is not shrunk
        coefficients = np.linalg.solve(x.T @ x + penalty, x.T @ targets[inside])  # (1 + senses, joints)
        angles = np.clip(coefficients[0], limits[:, 0], limits[:, 1])
        gains = np.clip(coefficients[1:].T, -GAIN_SCALE, GAIN_SCALE)  # (joints, senses)
        rules.append(SensorAffineRule(box.low, box.high, tuple(map(float, angles)),
                                      tuple(tuple(map(float, row)) for row in gains)))
    return rules


def controller_of(rules: list[SensorRule], limits: np.ndarray) -> SensorBSR:
    """The bank the student's rules make: affine rules keep to the joints' limits as the env's do."""
    if rules and isinstance(rules[0], SensorAffineRule):
        return SensorAffineBSR(tuple(rules), tuple((float(lo), float(hi)) for lo, hi in limits))
    return SensorBSR(tuple(rules))


class Lesson:
    """One motion played by the student (``rules``; without them, by the teacher alone), mixed with
    the teacher at rate ``beta``; every sense point read is labelled with the teacher's target.

    The loop is the sensor controller's own (:class:`bsr_gym.controllers.sensor_bsr.SensorPolicy`):
    senses read every control period, a rule chosen, its posture followed with the command lag;
    a reading that is the teacher's takes the teacher's target instead. With ``beta=0`` it plays
    exactly what the env plays for the student's vector (the script checks it).

    ``model`` (``--student mlp``, the control): a regressor of the same senses (unit targets) answers
    instead of the rules; it is not a BSR controller, but it reads and acts exactly as one does."""

    def __init__(self, env, gains, rules: list[SensorRule] | None, beta: float, rng: np.random.Generator,
                 model=None) -> None:
        senses = env._stage(Ground()).senses
        self.teacher = walker.FootPlacement(gains, env.character)
        self.limits = env.character.angle_limits
        dt, start = env.world.config.time_step, env.start_state.command
        full = SensorRule((-1.0,) * senses.size, (1.0,) * senses.size, tuple(start))
        self.student = controller_of(rules or [full], self.limits).policy(senses, start, dt)  # resets the senses' filter
        self.alone, self.beta, self.rng, self.model = rules is None and model is None, beta, rng, model
        self.senses, self.every = senses, steps_per_control(dt)
        self.command, self.target = np.array(start, float), np.array(start, float)
        self.points: list[np.ndarray] = []
        self.labels: list[np.ndarray] = []

    def __call__(self, i: int, q: np.ndarray, body) -> np.ndarray:
        teacher = self.teacher.decide(i, q, body)
        if i % self.every == 0:
            s = self.senses.read(q)
            self.points.append(s)
            self.labels.append(to_unit(teacher, self.limits[:, 0], self.limits[:, 1]))
            if self.alone or self.rng.random() < self.beta:
                self.target = teacher
            elif self.model is not None:
                unit = np.clip(self.model.predict(s.reshape(1, -1))[0], -1.0, 1.0)
                self.target = from_unit(unit, self.limits[:, 0], self.limits[:, 1])
            elif (rule := self.student.choose(s)) >= 0:
                self.target = self.student.respond(rule, s)
        self.command += (self.target - self.command) * self.student.alpha
        return self.command


def lessons(env, gains, rules, beta: float, scenarios, seed: int,
            model=None) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Sense points, labels, and how long each scenario lasted (s), over ``scenarios``."""
    rng = np.random.default_rng(seed)
    points, labels, lasted = [], [], []
    for scenario in scenarios:
        lesson = Lesson(env, gains, rules, beta, rng, model)
        trajectory = env.play_policy(lesson, scenario)
        points += lesson.points
        labels += lesson.labels
        lasted.append(float(trajectory.times[-1]))
    return np.array(points), np.array(labels), lasted


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teacher", required=True, help="walker.json of studies/bob_sensor_walker/bob_feedback_walker.py")
    parser.add_argument("--out", required=True, help="a folder for seed.json and the log")
    parser.add_argument("--rules", type=int, default=24)
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--scenarios", type=int, default=12, help="training scenarios per iteration")
    parser.add_argument("--horizon", type=float, default=10.0)
    parser.add_argument("--min-leaf", type=int, default=20, help="fewest sense points in a leaf")
    parser.add_argument("--student", choices=("tree", "affine", "mlp"), default="tree",
                        help="tree: the sensor BSR controller (a regression tree's leaves, --rules of them); "
                             "affine: the same boxes, each answering with a least-squares affine fit (sensor-affine); "
                             "mlp: the control, a 256x256 MLP of the same senses read the same way (not a BSR)")
    args = parser.parse_args()
    for name, value, least in (("--rules", args.rules, 2), ("--iterations", args.iterations, 1),
                               ("--scenarios", args.scenarios, 1), ("--min-leaf", args.min_leaf, 1)):
        if value < least:
            parser.exit(2, f"bob_imitation: {name} must be {least} or more, got {value}\n")
    if not args.horizon > 0:
        parser.exit(2, f"bob_imitation: --horizon must be a duration > 0 (s), got {args.horizon}\n")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        parser.exit(2, f"bob_imitation: --out {out} is a file, not a folder\n")
    try:
        kind, gains, _, _ = walker.load_walker(args.teacher)
    except ValueError as error:
        parser.exit(2, f"bob_imitation: --teacher {error}\n")
    if kind != "state":  # the sense walker's decide() takes senses, not (i, q, body)
        parser.exit(2, f"bob_imitation: {args.teacher} is a {kind!r} walker; the teacher is the state "
                       "walker of studies/bob_sensor_walker/bob_feedback_walker.py (without --senses)\n")
    try:
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor
        from sklearn.tree import DecisionTreeRegressor
    except ImportError:
        parser.exit(2, "bob_imitation: the regression tree is scikit-learn's: pip install scikit-learn\n")
    out.mkdir(parents=True, exist_ok=True)
    controller = "sensor-affine" if args.student == "affine" else "sensor"
    env = gym.make("BSR/BobBiped-v0", n_rules=args.rules, horizon=args.horizon, controller=controller).unwrapped
    scenarios = as_scenarios(training_scenarios(args.scenarios, 12, horizon=args.horizon))
    points, labels, lasted = lessons(env, gains, None, 1.0, scenarios, 0)
    log = [{"iteration": "teacher", "lasted": lasted}]
    print(f"teacher: lasted {np.round(lasted, 1).tolist()} s", flush=True)
    best = (-np.inf, None, None)  # mean seconds up alone, and the student: its rules, or the regressor
    for iteration in range(args.iterations):
        rules, model = None, None
        if args.student in ("tree", "affine"):
            tree = DecisionTreeRegressor(max_leaf_nodes=args.rules, min_samples_leaf=args.min_leaf, random_state=0)
            tree.fit(points, labels)
            rules = (tree_rules(tree, points.shape[1], env.character.angle_limits) if args.student == "tree" else
                     affine_rules(tree, points, labels, env.character.angle_limits))
            rules += [rules[-1]] * (args.rules - len(rules))  # a tree with fewer leaves: repeat one (it never wins a tie)
        else:
            with warnings.catch_warnings():  # 200 epochs are the budget, converged or not
                warnings.simplefilter("ignore", ConvergenceWarning)
                model = MLPRegressor(hidden_layer_sizes=(256, 256), max_iter=200, early_stopping=True,
                                     random_state=0).fit(points, labels)
        _, _, alone = lessons(env, gains, rules, 0.0, scenarios, 0, model)
        score = float(np.mean(alone))
        if score > best[0]:
            best = (score, rules, model)
        beta = max(0.0, 0.5 * (1 - iteration / max(1, args.iterations - 2)))
        new_points, new_labels, _ = lessons(env, gains, rules, beta, scenarios, iteration + 1, model)
        points, labels = np.concatenate([points, new_points]), np.concatenate([labels, new_labels])
        log.append({"iteration": iteration, "beta": beta, "points": len(points), "student_lasted": alone})
        print(f"{iteration}: student alone lasted {np.round(alone, 1).tolist()} s (mean {score:.2f}); "
              f"then beta {beta:.2f}, {len(points)} points", flush=True)
    _, rules, model = best
    if rules is not None:
        vector = env.genome.encode(controller_of(rules, env.character.angle_limits))
        made = gym.make("BSR/BobBiped-v0", n_rules=args.rules, horizon=args.horizon, controller=controller)
        made.reset(seed=0)
        fitness = made.step(vector)[1]
        kwargs = {"n_rules": args.rules, **({"controller": controller} if controller != "sensor" else {})}
        write_atomic(out / "seed.json", json.dumps({"env_id": "BSR/BobBiped-v0", "env_kwargs": kwargs,
                                                    "x": vector.tolist(), "fitness": fitness,
                                                    "mean_seconds_lasted": best[0], "log": log}, indent=1))
        print(f"seed: {out / 'seed.json'} (fitness {fitness:.3f} on the nominal {args.horizon:g} s)")
    else:  # the control is not a controller of this suite: kept only to be played again
        write_atomic(out / "student.pkl", pickle.dumps(model))
        write_atomic(out / "log.json", json.dumps({"mean_seconds_lasted": best[0], "log": log}, indent=1))
        print(f"student: {out / 'student.pkl'}")
    held_out_test(gains, rules, model, controller)


def held_out_test(gains, rules, model, controller: str = "sensor") -> int:
    """The student alone on the held-out flat set (20 s, the sensor controller's loop): survivors."""
    env = gym.make("BSR/BobBiped-v0", n_rules=max(2, len(rules or ())), horizon=20.0, controller=controller).unwrapped
    print("student:", flush=True)
    return walker.held_out_test(env, lambda: Lesson(env, gains, rules, 0.0, np.random.default_rng(0), model))


if __name__ == "__main__":
    main()
