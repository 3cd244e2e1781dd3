"""Expert trajectories: ``usar generate`` (the faux-human planning agents) on
the top-left region for one configuration, converted to a compact file.

Each log's state lines give the three agents' actions per step; the
observations are not stored but re-made by replaying the episode through
``usar.GridEnv`` from its seed (exact: the final score is checked against
the log), so a dataset of 2000 episodes is a few MB. The expert's own
per-episode counters (reward, rubble, stabilized, evacuated) come from that
replay and are the "expert" reference of the figures.

    python -m il.data --usar PATH --config fixed-hard --episodes 2000 --out DIR
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

import usar

from .common import CONFIGS, entropy_seed, episode_metrics


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--usar", required=True, help="the usar CLI")
    p.add_argument("--config", choices=sorted(CONFIGS), required=True)
    p.add_argument("--episodes", type=int, default=2000)
    p.add_argument("--seed", type=int, default=None, help="parent seed of episode 0 (default: OS entropy)")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    seed = a.seed if a.seed is not None else entropy_seed()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    logs = out / f"logs-{a.config}"
    cfg_path = out / f"{a.config}.config.json"
    cfg_path.write_text(json.dumps(CONFIGS[a.config]))
    t0 = time.perf_counter()
    shutil.rmtree(logs, ignore_errors=True)
    res = subprocess.run(
        [a.usar, "generate", "--config", str(cfg_path), "--episodes", str(a.episodes), "--seed", str(seed),
         "--jobs", str(a.jobs), "--out", str(logs)],
        check=True, capture_output=True, text=True,
    )
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    t_gen = time.perf_counter() - t0
    seeds, actions, scores, rows = [], [], [], []
    config = None
    for f in sorted(logs.glob("episode-*.jsonl")):
        log = usar.read_log(f)
        start = log.start()
        config = start["config"]
        s = log.steps()
        seeds.append(int(start["seeds"]["parent"]))
        actions.append(s["actions"])
        scores.append(int(s["score"][-1]))
    # Replay every episode once: checks the replay and records the expert's counters.
    env = usar.GridEnv(config=config)
    names = env.possible_agents
    for sd, act, sc in zip(seeds, actions, scores):
        env.reset(seed=sd)
        events, rew = [], 0.0
        for k in range(len(act)):
            _, r, *_ = env.step(dict(zip(names, act[k].tolist())))
            rew += sum(r.values())
            events += env.events()
            if not env.agents:
                break
        if env.score != sc:
            raise SystemExit(f"episode seed {sd}: replay scores {env.score}, the log {sc}")
        rows.append(episode_metrics(events, rew, sc))
    np.savez_compressed(
        out / f"{a.config}.npz",
        seeds=np.array(seeds, np.uint64),
        # Padded to the longest episode (an episode can end early when every
        # victim is out); the replay stops at the episode's end.
        actions=np.stack([np.pad(a, ((0, max(map(len, actions)) - len(a)), (0, 0))) for a in actions]).astype(np.uint8),
        lengths=np.array([len(a) for a in actions], np.int32),
        scores=np.array(scores, np.int32),
        **{f"expert_{k}": np.array([r[k] for r in rows], np.float32) for k in rows[0]},
    )
    meta = {"config_name": a.config, "config": config, "episodes": len(seeds), "seed": seed,
            "episode_seeds": "seed + k (usar generate)", "generate": summary, "generate_s": round(t_gen, 1),
            "total_s": round(time.perf_counter() - t0, 1),
            "expert_mean": {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}}
    (out / f"{a.config}.json").write_text(json.dumps(meta, indent=1))
    shutil.rmtree(logs)
    print(json.dumps({k: meta[k] for k in ("config_name", "episodes", "seed", "generate_s", "total_s", "expert_mean")}))


if __name__ == "__main__":
    main()
