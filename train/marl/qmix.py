"""QMix and VDN from BenchMARL (TorchRL) on the PettingZoo ``usar.GraphEnv``.

The thesis's value-factorisation baselines (section 4.3.1) from a maintained
library instead of hand-written code: BenchMARL's ``QmixConfig`` /
``VdnConfig`` with its MLP agent network (64 x 64, shared by the three
agents, plain agent indexing: the observation ends with the one-hot agent
index), on ``usar.GraphEnv`` wrapped by TorchRL's ``PettingZooWrapper``,
all three agents in one group, the environment's action masks applied, the
global state (``GraphEnv.state()``) given to the QMix mixer. Rewards are the
team reward for every agent (``agent_rewards: shared``): value factorisation
learns a team value. gamma 0.7 as the thesis used for every baseline.

Every ``--eval-every`` frames the greedy policy plays 10 evaluation episodes
on their own environment; M1 and the task counters come from
``GraphEnv.stats()``, intervals bootstrapped from 20 resamples as for the
other methods. Seeds from the OS entropy unless ``--seed`` is given.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import usar

from .common import STATS, bootstrap_ci, entropy_seed, stats_row


from benchmarl.environments.common import TaskClass  # noqa: E402
from torchrl.data import Composite  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import MarlGroupMapType  # noqa: E402


class _GraphEnv(usar.GraphEnv):
    """``GraphEnv`` whose reset infos carry the episode seed as a string:
    TorchRL stores infos in int64 tensors and a 64-bit seed overflows them."""

    def reset(self, seed=None, options=None):
        obs, infos = super().reset(seed=seed, options=options)
        return obs, {a: {} for a in infos}


class UsarGraphTask(TaskClass):
    """A BenchMARL task: ``usar.GraphEnv`` (config in ``self.config``) through TorchRL's PettingZoo wrapper."""

    def get_env_fun(self, num_envs, continuous_actions, seed, device):
        cfg = dict(self.config)
        return lambda: PettingZooWrapper(
            env=_GraphEnv(**cfg),
            return_state=True,
            group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
            categorical_actions=True,
            seed=seed,
            device=device,
        )

    def supports_continuous_actions(self):
        return False

    def supports_discrete_actions(self):
        return True

    def has_render(self, env):
        return False

    def max_steps(self, env):
        return self.config["max_steps"]

    def group_map(self, env):
        return env.group_map

    def _only(self, env, keep):
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != keep:
                    del spec[group][key]
        if "state" in spec.keys():
            del spec["state"]
        return spec

    def observation_spec(self, env):
        return self._only(env, "observation")

    def action_mask_spec(self, env):
        return self._only(env, "action_mask")

    def info_spec(self, env):
        return None

    def state_spec(self, env):
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_spec(self, env):
        return env.full_action_spec

    @staticmethod
    def env_name():
        return "usar_graph"


def make_task(region: str) -> UsarGraphTask:
    return UsarGraphTask(
        name=f"USAR_{region.upper()}",
        config={"region": region, "max_steps": 400, "agent_rewards": "shared"},
    )


@torch.no_grad()
def evaluate_policy(policy, task, episodes: int, seed: int) -> list[dict]:
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    env = task.get_env_fun(1, False, seed, "cpu")()
    rows = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for k in range(episodes):
            env.set_seed(usar.child_seed(seed, k) % (1 << 31))
            env.rollout(400, policy=policy, break_when_any_done=True)
            rows.append(stats_row(env._env.stats()))
    return rows


from benchmarl.experiment import Callback  # noqa: E402


class M1Eval(Callback):
    """Every ``every`` collected frames (and at the start): M1 of the greedy policy over evaluation episodes."""

    def __init__(self, task, args, every, eval_seed, evals, t0):
        super().__init__()
        self.task, self.args, self.every, self.eval_seed, self.evals, self.t0 = task, args, every, eval_seed, evals, t0
        self.frames, self.next = 0, 0

    def record(self):
        args, evals = self.args, self.evals
        rows = evaluate_policy(self.experiment.policy, self.task, args.eval_episodes, usar.child_seed(self.eval_seed, len(evals)))
        e = {"steps": self.frames, "wall_s": round(time.perf_counter() - self.t0, 1)}
        for k in STATS:
            m, lo, hi = bootstrap_ci([r[k] for r in rows], seed=len(evals) + 1)
            e[k] = {"mean": m, "lo": lo, "hi": hi}
        evals.append(e)
        print(f"[{args.region} {args.algorithm}] {self.frames} frames {e['wall_s']} s: M1 {e['m1']['mean']:.1f} [{e['m1']['lo']:.1f}, {e['m1']['hi']:.1f}]", flush=True)

    def on_setup(self):
        if not self.args.skip_initial_eval:
            self.record()
        self.next = self.every

    def on_batch_collected(self, batch):
        self.frames += batch.numel()
        if self.frames >= self.next:
            self.record()
            self.next += self.every


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--region", default="left")
    p.add_argument("--algorithm", choices=["qmix", "vdn"], default="qmix")
    p.add_argument("--frames", type=int, default=60_000)
    p.add_argument("--eval-every", type=int, default=None, help="default: frames / 4")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--skip-initial-eval", action="store_true", help="no evaluation of the untrained policy")
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    from benchmarl.algorithms import QmixConfig, VdnConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    seed = args.seed if args.seed is not None else entropy_seed()
    seed_bm = seed % (1 << 31)
    eval_seed = usar.child_seed(seed, 2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    task = make_task(args.region)
    every = args.eval_every or args.frames // 4
    evals: list[dict] = []
    t0 = time.perf_counter()

    cfg = ExperimentConfig.get_from_yaml()
    cfg.gamma = 0.7
    cfg.lr = 5e-4
    cfg.max_n_frames = args.frames
    cfg.off_policy_collected_frames_per_batch = 2000
    cfg.off_policy_n_envs_per_worker = 1
    cfg.off_policy_n_optimizer_steps = 100
    cfg.off_policy_train_batch_size = 128
    cfg.off_policy_memory_size = 100_000
    cfg.exploration_eps_init = 1.0
    cfg.exploration_eps_end = 0.05
    cfg.exploration_anneal_frames = args.frames // 2
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = []
    cfg.create_json = False
    cfg.save_folder = str(out)
    cfg.checkpoint_at_end = False
    algo = (QmixConfig if args.algorithm == "qmix" else VdnConfig).get_from_yaml()
    model = MlpConfig.get_from_yaml()
    model.num_cells = [64, 64]
    exp = Experiment(task=task, algorithm_config=algo, model_config=model, seed=seed_bm, config=cfg, callbacks=[M1Eval(task, args, every, eval_seed, evals, t0)])
    exp.run()
    if not evals or evals[-1]["steps"] < args.frames:
        exp.callbacks[0].frames = max(exp.callbacks[0].frames, args.frames)
        exp.callbacks[0].record()
    metrics = {
        "region": args.region,
        "method": args.algorithm,
        "library": "benchmarl",
        "seed": seed,
        "benchmarl_seed": seed_bm,
        "eval_seed": eval_seed,
        "steps": args.frames,
        "wall_s": round(time.perf_counter() - t0, 1),
        "args": vars(args),
        "config": {"gamma": cfg.gamma, "lr": cfg.lr, "frames_per_batch": 2000, "optimizer_steps_per_batch": 100,
                   "train_batch": 128, "memory": 100_000, "eps": [1.0, 0.05, args.frames // 2], "mlp": [64, 64],
                   "rewards": "shared"},
        "evals": evals,
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    print(f"[{args.region} {args.algorithm}] done: {args.frames} frames in {metrics['wall_s']:.0f} s, seed {seed}")


if __name__ == "__main__":
    main()
