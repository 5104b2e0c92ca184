#!/usr/bin/env python
"""Record a set of grasp trials once, replay it under any code or physics schedule, compare.

    # 1. the trial set: candidate pre-grasps of seeded episodes, with the world state each
    #    trial starts from (the env's observation) and the compiled model
    python scripts/trial_equivalence.py record --out runs/trialset --scenario table \\
        --procedural 40 --episodes 20 --seed 0
    # 2. run every trial of the set (the same code twice must agree bit for bit; a coarser
    #    schedule: --timestep / --control-hz; another trial protocol: --trial KEY=VALUE)
    python scripts/trial_equivalence.py run --set runs/trialset --out runs/ref.npz
    python scripts/trial_equivalence.py run --set runs/trialset --out runs/fast.npz \\
        --timestep 0.004 --control-hz 50
    # 3. outcome agreement and every disagreement (``--bitwise``: final states identical too)
    python scripts/trial_equivalence.py compare runs/ref.npz runs/fast.npz

A recorded trial is what ``env.step(slot)`` would run at that observation: the pre-grasp,
preshape, target object and trial config the env passes, from the observation's
``mj_getState`` (mjSTATE_INTEGRATION) followed by ``mj_forward``, in a ``Scene`` made from the
saved model, so a replay needs no perception and is immune to perception changes. Several
``record`` calls may write into one set (cases are appended). ``run`` sets ``opt.timestep``
of the saved model (compile-time nothing else depends on it) and the arm's control rate;
``--option KEY=VALUE`` sets a MuJoCo solver option of it (e.g. ``impratio=10``: the friction
impedance of the scenes before 2026-12-15), ``--hand KEY=VALUE`` a field of the hand
controller's ``HandConfig`` (e.g. ``breakaway_torque=1.2``).
Exit status 0; 2 with a one-line message on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import fields, replace
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import yaml

import shapegrasp_env  # noqa: F401  (registers the env ids)
from shapegrasp_env.config import replace as config_replace
from shapegrasp_env.evaluation.evaluate import (
    add_procedural_classes_argument,
    procedural_classes_from_args,
)
from shapegrasp_env.sim.arm import ArmConfig
from shapegrasp_env.sim.hand import HandConfig
from shapegrasp_env.sim.placement import SettleError
from shapegrasp_env.sim.scene import Scene, SceneConfig
from shapegrasp_env.sim.trial import TrialConfig, run_grasp_trial

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
SCENARIOS = {"table": "ShapeGrasp-Table-v0", "tripod": "ShapeGrasp-Tripod-v0"}
DETAIL_KEYS = ("first_touch", "approach_pos_error", "close_s", "contacts_closed",
               "rise_after_lift", "dropped_after_s", "contacts_end", "error")
"""Trial details kept per run (to explain disagreements)."""


# ------------------------------------------------------------------------------ record
def record(args: argparse.Namespace) -> dict:
    """Append the candidate trials of ``--episodes`` seeded episodes to the set in ``--out``."""
    out = Path(args.out)
    (out / "models").mkdir(parents=True, exist_ok=True)
    index_path = out / "cases.json"
    cases = json.loads(index_path.read_text()) if index_path.exists() else []
    states = dict(np.load(out / "states.npz")) if (out / "states.npz").exists() else {}
    overrides = {}
    if args.procedural:
        overrides.update(procedural=args.procedural, procedural_seed=args.procedural_seed)
    classes = procedural_classes_from_args(args)
    if classes:
        overrides["procedural_classes"] = classes
    if args.objects_dir:
        overrides["objects_dir"] = args.objects_dir
    if args.objects:
        overrides["objects"] = tuple(args.objects.split(","))
    env = gym.make(SCENARIOS[args.scenario], fast=True, **overrides)
    base = env.unwrapped
    source = args.objects_dir or (f"procedural{args.procedural}" if args.procedural
                                  else "named")
    if classes:
        source += "_" + "_".join(classes)
    added, skipped = 0, []
    for seed in range(args.seed, args.seed + args.episodes):
        try:
            env.reset(seed=seed)
        except SettleError as exc:  # an object that finds no rest (e.g. off the tripod)
            skipped.append({"seed": seed, "error": str(exc)[:200]})
            continue
        scene = base._scene
        model_file = f"models/{args.scenario}_{source.replace('/', '_')}_{seed}.mjb"
        mujoco.mj_saveModel(scene.model, str(out / model_file), None)
        state = np.empty(mujoco.mj_stateSize(scene.model, STATE_SPEC))
        mujoco.mj_getState(scene.model, scene.data, state, STATE_SPEC)
        trial_cfg = base._trial_config()
        for slot, pregrasp in enumerate(base._table.slots):
            if pregrasp is None:
                continue
            key = f"case{len(cases)}"
            states[key] = state
            cases.append({
                "key": key, "scenario": args.scenario, "source": source, "seed": seed,
                "slot": slot, "strategy": pregrasp.strategy, "preshape": pregrasp.preshape,
                "pose": np.asarray(pregrasp.pose).tolist(), "object": base._target_body(pregrasp),
                "kind": scene.kind, "object_bodies": list(scene.object_bodies),
                "model": model_file, "hold_s": trial_cfg.hold_s,
                "lift_height": trial_cfg.lift_height,
            })
            added += 1
    env.close()
    index_path.write_text(json.dumps(cases, indent=1))
    np.savez_compressed(out / "states.npz", **states)
    return {"added": added, "cases": len(cases), "set": str(out), "skipped": skipped}


# ------------------------------------------------------------------------------ run
def run(args: argparse.Namespace) -> dict:
    """Run every case of ``--set``; write outcomes and final states to ``--out`` (.npz)."""
    root = Path(args.set)
    if not (root / "cases.json").exists():
        raise FileNotFoundError(f"no trial set in {root} (cases.json missing)")
    cases = json.loads((root / "cases.json").read_text())
    if args.keys:
        wanted = set(args.keys.split(","))
        cases = [c for c in cases if c["key"] in wanted]
    if args.limit:
        cases = cases[: args.limit]
    states = np.load(root / "states.npz")
    overrides = trial_overrides(args.trial or [])
    hand = replace(HandConfig(), **hand_overrides(args.hand or []))
    options = solver_options(args.option or [])
    arm = ArmConfig() if args.control_hz is None else ArmConfig(control_hz=args.control_hz)
    scene_cfg = SceneConfig(hand=hand)
    if args.timestep is not None:
        scene_cfg = replace(scene_cfg, timestep=args.timestep)
    models: dict[str, mujoco.MjModel] = {}
    rows: dict[str, list] = {k: [] for k in ("key", "outcome", "lift", "sim_s", "cpu_s")}
    finals, details = [], []
    for case in cases:
        if case["model"] not in models:
            models[case["model"]] = mujoco.MjModel.from_binary_path(str(root / case["model"]))
        model = models[case["model"]]
        model.opt.timestep = scene_cfg.timestep
        for key, value in options.items():
            setattr(model.opt, key, value)
        scene = Scene(model, case["kind"], case["object_bodies"], scene_cfg)
        mujoco.mj_setState(model, scene.data, states[case["key"]], STATE_SPEC)
        mujoco.mj_forward(model, scene.data)
        config = TrialConfig(hold_s=case["hold_s"], lift_height=case["lift_height"], arm=arm)
        if args.check_hz is not None:
            config = replace(config, check_hz=args.check_hz)
        config = replace(config, **overrides)
        pose = np.array(case["pose"])
        pose[:3, 3] += args.shift_mm * 1e-3 * pose[:3, 2]  # along the approach (hand z)
        c0 = time.process_time()
        out = run_grasp_trial(scene, pose, case["preshape"], config, case["object"])
        rows["cpu_s"].append(time.process_time() - c0)
        rows["key"].append(case["key"])
        rows["outcome"].append("held" if out.success else out.reason)
        rows["lift"].append(out.lift_height)
        rows["sim_s"].append(out.sim_time)
        d = scene.data
        finals.append(np.concatenate([d.qpos, d.qvel, d.act, [d.time]]))
        details.append({k: out.details[k] for k in DETAIL_KEYS
                        if k in out.details and out.details[k] is not None})
    width = max(len(f) for f in finals) if finals else 0
    final = np.full((len(finals), width), np.nan)
    for i, f in enumerate(finals):
        final[i, : len(f)] = f
    np.savez_compressed(args.out, final=final, details=json.dumps(details, default=float),
                        timestep=scene_cfg.timestep, control_hz=arm.control_hz,
                        **{k: np.array(v) for k, v in rows.items()})
    sim, cpu = float(np.sum(rows["sim_s"])), float(np.sum(rows["cpu_s"]))
    return {"trials": len(cases), "outcomes": dict(Counter(rows["outcome"])),
            "sim_s": sim, "cpu_s": cpu, "cpu_realtime_factor": sim / cpu if cpu else None,
            "out": args.out}


def _key_values(items: list[str], flag: str, known) -> list[tuple[str, str, str]]:
    """``(item, key, text)`` of each ``KEY=VALUE`` string of ``flag``; ValueError naming an
    item without ``=`` or with a key not in ``known``."""
    out = []
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or key not in known:
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE with KEY one of "
                             f"{', '.join(known)}")
        out.append((item, key, text))
    return out


def trial_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` strings (``--trial``) as ``TrialConfig`` fields, each value read as YAML
    (``false``, ``1.0``, ``stop``) and checked by the config loader (type, range); ValueError
    naming an unknown key or a bad value."""
    return _config_overrides(items, "--trial", TrialConfig(), exclude={"arm", "record"})


def hand_overrides(items: list[str]) -> dict:
    """``KEY=VALUE`` strings (``--hand``) as ``HandConfig`` fields (the TorqueSwitch and motor
    settings the hand controller reads: they are not in the saved model), checked likewise."""
    return _config_overrides(items, "--hand", HandConfig())


def _config_overrides(items: list[str], flag: str, base, exclude=frozenset()) -> dict:
    """The fields of dataclass ``base`` that ``KEY=VALUE`` strings of ``flag`` set, each value
    read as YAML and the result checked by the config loader."""
    known = sorted({f.name for f in fields(base)} - set(exclude))
    values = {}
    for item, key, text in _key_values(items, flag, known):
        try:
            values[key] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"{flag} {item!r}: {text!r} is not a YAML value") from None
    checked = config_replace(base, values, path=flag)
    return {key: getattr(checked, key) for key in values}


SOLVER_OPTIONS = ("impratio", "iterations", "ls_iterations", "noslip_iterations",
                  "noslip_tolerance", "tolerance", "ls_tolerance")
"""``MjOption`` fields ``run --option`` may set (the rest are the scene's, not the solver's)."""


def solver_options(items: list[str]) -> dict:
    """``KEY=VALUE`` strings (``--option``) as MuJoCo solver options of the saved models;
    ValueError naming an unknown key or a value that is not a non-negative number."""
    out: dict[str, float | int] = {}
    for item, key, text in _key_values(items, "--option", SOLVER_OPTIONS):
        integer = isinstance(getattr(mujoco.MjOption(), key), int)
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise ValueError(f"--option {item!r}: {key} takes {kind}") from None
        if not (value >= 0 and np.isfinite(value)) or (key == "impratio" and value <= 0):
            raise ValueError(f"--option {item!r}: {key} must be "
                             f"{'positive' if key == 'impratio' else 'non-negative'}")
        out[key] = value
    return out


# ------------------------------------------------------------------------------ compare
def compare(args: argparse.Namespace) -> dict:
    """Outcome agreement of two runs of one set, every disagreement, final-state equality."""
    a, b = _subset(np.load(args.a), np.load(args.b)), _subset(np.load(args.b), np.load(args.a))
    if not len(a["key"]):
        raise ValueError(f"{args.a} and {args.b} have no trial in common")
    if a["key"].tolist() != b["key"].tolist():
        raise ValueError(f"{args.a} and {args.b} list their trials in different orders")
    cases = {}
    if args.set:
        cases = {c["key"]: c for c in json.loads((Path(args.set) / "cases.json").read_text())}
    det_a, det_b = a["details"], b["details"]
    n = len(a["key"])
    differ = []
    for i in range(n):
        if a["outcome"][i] != b["outcome"][i]:
            case = cases.get(str(a["key"][i]), {})
            differ.append({
                "key": str(a["key"][i]), "source": case.get("source"), "seed": case.get("seed"),
                "strategy": case.get("strategy"), "object": case.get("object"),
                "a": str(a["outcome"][i]), "b": str(b["outcome"][i]),
                "lift_a": float(a["lift"][i]), "lift_b": float(b["lift"][i]),
                "details_a": det_a[i], "details_b": det_b[i]})
    same_state = [bool(np.array_equal(x, y, equal_nan=True)) for x, y in
                  zip(a["final"], b["final"], strict=True)] if a["final"].shape == \
        b["final"].shape else [False] * n
    result = {
        "trials": n, "agree": n - len(differ), "agreement": (n - len(differ)) / n if n else None,
        "outcomes_a": dict(Counter(a["outcome"].tolist())),
        "outcomes_b": dict(Counter(b["outcome"].tolist())),
        "transitions": dict(Counter(f"{d['a']} -> {d['b']}" for d in differ)),
        "identical_final_states": int(sum(same_state)),
        "cpu_realtime_factor_a": float(a["sim_s"].sum() / a["cpu_s"].sum()),
        "cpu_realtime_factor_b": float(b["sim_s"].sum() / b["cpu_s"].sum()),
        "disagreements": differ,
    }
    if args.bitwise and (differ or not all(same_state)):
        result["bitwise_equal"] = False
    elif args.bitwise:
        result["bitwise_equal"] = True
    return result


def _subset(run: np.lib.npyio.NpzFile, other: np.lib.npyio.NpzFile) -> dict:
    """The rows of ``run`` whose keys ``other`` has too, in ``run``'s order."""
    keep = np.isin(run["key"], other["key"])
    out = {k: run[k][keep] for k in ("key", "outcome", "lift", "sim_s", "cpu_s", "final")}
    out["details"] = [d for d, k in zip(json.loads(str(run["details"])), keep, strict=True)
                      if k]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="append candidate trials of seeded episodes to a set")
    rec.add_argument("--out", required=True, help="the trial set folder (appended to if it exists)")
    rec.add_argument("--scenario", choices=sorted(SCENARIOS), default="table",
                     help="scene of the recorded episodes (default table)")
    rec.add_argument("--episodes", type=int, default=10, help="seeded resets to record")
    rec.add_argument("--seed", type=int, default=0, help="seed of the first reset (then +1)")
    rec.add_argument("--procedural", type=int, default=0, help="N generated objects")
    rec.add_argument("--procedural-seed", type=int, default=0,
                     help="seed of the generated object set")
    add_procedural_classes_argument(rec)
    rec.add_argument("--objects-dir", help="every .obj/.stl in DIR is one object (metres)")
    rec.add_argument("--objects", help="comma list of named objects (default: all)")
    rn = sub.add_parser("run", help="run every trial of a set")
    rn.add_argument("--set", required=True, help="the trial set folder (record)")
    rn.add_argument("--out", required=True, help="outcomes and final states (.npz)")
    rn.add_argument("--timestep", type=float, help="physics timestep, s (default 0.002)")
    rn.add_argument("--control-hz", type=float, help="arm control rate (default 100)")
    rn.add_argument("--check-hz", type=float, help="rate of the lost-contact check")
    rn.add_argument("--limit", type=int, default=0, help="only the first N cases")
    rn.add_argument("--keys", help="only these cases (comma list of keys)")
    rn.add_argument("--shift-mm", type=float, default=0.0,
                    help="move each pre-grasp this far along its approach (sensitivity)")
    rn.add_argument("--trial", action="append", metavar="KEY=VALUE",
                    help="a TrialConfig field for every trial (repeatable), e.g. "
                         "--trial guarded=false --trial approach_s=1.0")
    rn.add_argument("--hand", action="append", metavar="KEY=VALUE",
                    help="a HandConfig field for every trial (repeatable), e.g. "
                         "--hand breakaway_torque=1.2")
    rn.add_argument("--option", action="append", metavar="KEY=VALUE",
                    help="a MuJoCo solver option of every saved model (repeatable), e.g. "
                         "--option noslip_iterations=10 (one of: "
                         + ", ".join(SOLVER_OPTIONS) + ")")
    cmp_ = sub.add_parser("compare", help="outcome agreement of two runs")
    cmp_.add_argument("a", help="one run (.npz)")
    cmp_.add_argument("b", help="the other run of the same set (.npz)")
    cmp_.add_argument("--set", help="the trial set (names the objects of disagreements)")
    cmp_.add_argument("--bitwise", action="store_true", help="exit 1 unless identical")
    cmp_.add_argument("--json", help="write the comparison to this file")
    args = parser.parse_args(argv)
    try:
        if args.command == "record":
            if args.episodes < 1:
                raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
            result = record(args)
        elif args.command == "run":
            result = run(args)
        else:
            result = compare(args)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"trial_equivalence: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(result, indent=1, default=str)
    if getattr(args, "json", None):
        Path(args.json).write_text(text)
    print(text if args.command != "compare" else
          json.dumps({k: v for k, v in result.items() if k != "disagreements"}, indent=1))
    if args.command == "compare":
        for d in result["disagreements"]:
            print(f"  {d['key']} {d['source']} seed {d['seed']} {d['strategy']} {d['object']}: "
                  f"{d['a']} -> {d['b']}  {d['details_a']} | {d['details_b']}")
        return 1 if result.get("bitwise_equal") is False else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
