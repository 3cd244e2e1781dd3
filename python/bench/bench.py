"""Throughput of the Python APIs, in one run on this machine.

1. ini/multigrid (PyPI ``multigrid==0.1.0``): its Empty environment with 3
   agents on a 22 x 22 grid (484 cells, the closest square to our top-left
   region's 17 x 28 = 476 cells), through its own PettingZoo wrapper, with
   observations, random actions: joint steps/s.
2. ``usar.GridEnv`` through the PettingZoo API with observations (the dense
   (ROW, COL, 6) tensors of the three agents), random actions, on the
   top-left region and on the full Saturn map: joint steps/s.
3. ``usar.VecGraphEnv``, the batched graph API, with observations copied out
   every step and a masked random policy computed in numpy: agent-steps/s
   (with and without the policy's time).

Run: ``python python/bench/bench.py [--seconds S] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings

import numpy as np

import usar


def timed(fn, seconds: float) -> tuple[int, float]:
    """Calls fn() (which returns units done) until `seconds` pass; returns (units, elapsed)."""
    fn()  # warm up
    n, t0 = 0, time.perf_counter()
    while True:
        n += fn()
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n, dt


def bench_multigrid(seconds: float, size: int = 22) -> float:
    from multigrid.envs import EmptyEnv
    from multigrid.pettingzoo import PettingZooWrapper

    env = PettingZooWrapper(EmptyEnv(size=size, agents=3, agent_start_pos=None, max_steps=10**9))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    n_actions = env.action_space(env.agents[0]).n

    def chunk() -> int:
        acts = rng.integers(0, n_actions, size=(1000, 3)).tolist()
        for a in acts:
            _, _, term, trunc, _ = env.step({0: a[0], 1: a[1], 2: a[2]})
            if not env.agents:
                env.reset()
        return len(acts)

    n, dt = timed(chunk, seconds)
    return n / dt


def bench_grid(seconds: float, region: str) -> float:
    env = usar.GridEnv(region=region, planning=False)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    names = env.possible_agents

    def chunk() -> int:
        acts = rng.integers(0, 8, size=(1000, 3)).tolist()
        for a in acts:
            obs, rew, term, trunc, infos = env.step({names[0]: a[0], names[1]: a[1], names[2]: a[2]})
            if not env.agents:
                env.reset()
        return len(acts)

    n, dt = timed(chunk, seconds)
    return n / dt


def bench_graph_batched(seconds: float, n_envs: int, region: str = "left") -> tuple[float, float]:
    v = usar.VecGraphEnv(n_envs=n_envs, region=region, seed=0)
    rng = np.random.default_rng(0)
    per_call = n_envs * v.n_agents
    stepping = [0.0]

    def chunk() -> int:
        for _ in range(50):
            a = usar.masked_random_actions(v.masks, rng)
            t = time.perf_counter()
            v.step(a)
            stepping[0] += time.perf_counter() - t
        return 50 * per_call

    stepping[0] = 0.0
    n, dt = timed(chunk, seconds)
    # The warm-up call's stepping time is in `stepping` too; it is one chunk in many.
    return n / dt, (n + 50 * per_call) / stepping[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    p.add_argument("--envs", type=int, default=256, help="environments in the graph batch")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args()
    warnings.simplefilter("ignore")
    r = {
        "machine": f"{platform.processor() or platform.machine()}, Python {platform.python_version()}",
        "multigrid_22x22_steps_per_s": bench_multigrid(args.seconds),
        "grid_top_left_steps_per_s": bench_grid(args.seconds, "top-left"),
        "grid_full_steps_per_s": bench_grid(args.seconds, "full"),
    }
    with_policy, stepping_only = bench_graph_batched(args.seconds, args.envs)
    r["graph_batched_envs"] = args.envs
    r["graph_batched_agent_steps_per_s"] = with_policy
    r["graph_batched_agent_steps_per_s_stepping_only"] = stepping_only
    r["ratio_grid_top_left_vs_multigrid"] = r["grid_top_left_steps_per_s"] / r["multigrid_22x22_steps_per_s"]
    r["ratio_grid_full_vs_multigrid"] = r["grid_full_steps_per_s"] / r["multigrid_22x22_steps_per_s"]
    if args.json:
        print(json.dumps(r))
        return
    mg = r["multigrid_22x22_steps_per_s"]
    print(f"machine: {r['machine']}")
    print(f"multigrid 0.1.0, Empty 22x22, 3 agents, PettingZoo   {mg:>12,.0f} joint steps/s")
    print(f"usar.GridEnv top-left 17x28, PettingZoo, obs          {r['grid_top_left_steps_per_s']:>12,.0f} joint steps/s  ({r['ratio_grid_top_left_vs_multigrid']:.1f}x multigrid)")
    print(f"usar.GridEnv full 76x139, PettingZoo, obs             {r['grid_full_steps_per_s']:>12,.0f} joint steps/s  ({r['ratio_grid_full_vs_multigrid']:.1f}x multigrid)")
    print(f"usar.VecGraphEnv left, {args.envs} envs, obs, masked random {with_policy:>12,.0f} agent-steps/s (policy included)")
    print(f"                                       stepping only   {stepping_only:>12,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
