"""Running a curriculum (:mod:`.curriculum`) with one :class:`~.trainer.Trainer` in one run folder.

The trainer's checkpoint carries the curriculum's state (stage, where it started, the reward log of
the criteria), so a restart continues the stage it was in, replay included. Files in ``logdir``:

- what the trainer writes (``checkpoint.pt``, ``replay.npz``, ``policy.pt``, ``metrics.jsonl``,
  ``episodes.jsonl``; every line tagged with its ``stage``);
- ``curriculum.json``: the stages so far, with the env step each started and ended at, the reason
  it ended and the wall time (Figure 4's boundaries);
- ``progress.json``: ``stage``, ``stage_index``, ``stages``, ``env_steps``, ``episodes``,
  ``last_return``, ``done``, ``updated_unix`` (what a sweep's status table reads);
- ``policies/<k>_<stage>.pt``: the weights-only policy at the end of each stage (the milestones);
- ``branches/<k>_<stage>/``: the training state at the end of a stage marked ``branch: true``
  (hard links), where ablations start from.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import torch

from avsn.config import from_dict, to_dict

from .curriculum import Curriculum, Stage, criterion_met, train_presets
from .progress import StopRequest
from .train_config import TrainConfig
from .trainer import CHECKPOINT, POLICY, REPLAY, Trainer
from .weights import export_policy, init_from_policy

log = logging.getLogger("avsn.agent")

STATE = "curriculum.json"
PROGRESS = "progress.json"
BRANCHES = "branches"
STATE_FILES = (CHECKPOINT, REPLAY, POLICY)


def link_state(src: Path, dst: Path) -> None:
    """Hard-link a run's training state into ``dst``: no copy of the replay (gigabytes); the source
    run replaces its files atomically (a new inode), so the links keep the state of this moment."""
    dst.mkdir(parents=True, exist_ok=True)
    for name in STATE_FILES:
        target = dst / name
        if target.exists():
            target.unlink()
        os.link(src / name, target)


@dataclass
class StageRecord:
    index: int
    name: str
    env: str
    start_steps: int
    end_steps: int | None = None
    reason: str | None = None
    start_wall_s: float = 0.0
    end_wall_s: float | None = None


@dataclass
class CurriculumState:
    stage_index: int = 0
    stage_start_steps: int = 0
    outcome0: int = 0  # index into trainer.outcomes where this stage's attempts begin
    reward0: float = 0.0  # trainer.reward_total when this stage began
    reward_log: list[tuple[int, float]] = field(default_factory=list)  # (stage steps, stage reward)
    history: list[StageRecord] = field(default_factory=list)
    done: bool = False
    branched_from: str | None = None
    init_from: str | None = None  # the policy file a fresh run's weights came from


def train_config(cur: Curriculum, logdir: str, seed: int, device: str, stage: int = 0) -> TrainConfig:
    """The preset's TrainConfig fields, then the curriculum's ``train:`` fields, then the run's; the
    environments of stage ``stage``."""
    fields = {**train_presets()[cur.train_preset], **cur.train}
    fields["overrides"] = [*fields.get("overrides", []), *cur.overrides]
    st = cur.stages[stage]
    fields.update(
        env=st.env,
        env_kwargs=cur.stage_kwargs(st),
        env_modules=list(cur.env_modules),
        steps=sum(s.max_steps for s in cur.stages),
        logdir=str(logdir),
        seed=seed,
        device=device,
    )
    return from_dict(TrainConfig, fields, source=f"train preset {cur.train_preset}")


def stage_hint(logdir: Path, stages: int) -> int:
    """The stage a resumed run is probably in (``progress.json``), so that its environments are
    spawned once; the checkpoint's curriculum state decides, and a wrong hint costs one respawn."""
    try:
        index = int(json.loads((logdir / PROGRESS).read_text())["stage_index"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0
    return min(max(index, 0), stages - 1) if (logdir / CHECKPOINT).exists() else 0


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


class CurriculumRunner:
    def __init__(
        self,
        cur: Curriculum,
        logdir: str | Path,
        seed: int = 0,
        device: str = "auto",
        progress=True,
        init_weights: str | None = None,
        init_reset: tuple[str, ...] = (),
        start_stage: int = 0,
    ):
        """``init_weights``: a policy file whose weights a *fresh* run starts from (its networks in
        ``init_reset`` keep their fresh initialization); a resumed run ignores it. ``start_stage``:
        the stage a fresh run begins in (a run that lost its folder continues from a milestone
        policy of the stage before); a resumed run's checkpoint decides its stage."""
        self.cur = cur
        self.logdir = Path(logdir)
        existed = self.logdir.exists()
        resumed = (self.logdir / CHECKPOINT).exists()
        hint = stage_hint(self.logdir, len(cur.stages)) if resumed else start_stage
        tcfg = train_config(cur, str(self.logdir), seed, device, hint)
        tcfg.progress = progress
        self.trainer = Trainer(tcfg)
        self.state = CurriculumState()
        self._reason: str | None = None
        branched = cur.start_from is not None and not (self.logdir / CHECKPOINT).exists()
        if branched:
            link_state(Path(cur.start_from), self.logdir)
        if self.trainer.resume_if_saved() and branched:
            self._start_branch(Path(cur.start_from))
        elif "curriculum" in self.trainer.extra:
            self.state = from_dict(CurriculumState, self.trainer.extra["curriculum"], source="checkpoint")
            if not self.state.done:
                st = cur.stages[self.state.stage_index]
                tc = self.trainer.tcfg
                if (st.env, cur.stage_kwargs(st)) != (tc.env, tc.env_kwargs):  # the hint was wrong
                    self.trainer.switch_envs(st.env, cur.stage_kwargs(st))
                log.info(
                    "continuing stage %d (%s) at env step %d",
                    self.state.stage_index,
                    st.name,
                    self.trainer.env_steps,
                )
        fresh = self.trainer.env_steps == 0 and not self.state.history
        if init_weights and fresh:
            try:
                meta = init_from_policy(self.trainer.agent, init_weights, list(init_reset))
            except ValueError:  # a file of other networks: leave no half-made run behind
                self.trainer.close()
                if not existed:
                    shutil.rmtree(self.logdir)
                raise
            reset = f"; fresh {', '.join(init_reset)}" if init_reset else ""
            self.state.init_from = f"{init_weights} ({json.dumps(meta)}{reset})"
            log.info("starting from the weights of %s", self.state.init_from)
        elif init_weights:
            log.info("resuming %s: --init-weights %s is not applied again", self.logdir, init_weights)
        if not self.state.history:
            k = start_stage if fresh else 0
            self.state.stage_index = k
            self.state.history.append(StageRecord(k, cur.stages[k].name, cur.stages[k].env, 0))
            if k:
                log.info("a fresh run: starting at stage %d (%s)", k, cur.stages[k].name)
        elif start_stage:
            log.info("resuming %s: the checkpoint's stage is kept, not --start-stage", self.logdir)

    def _start_branch(self, source: Path) -> None:
        """Continue another run's training state through this curriculum's stages, from stage 0."""
        tr, st = self.trainer, self.cur.stages[0]
        self.state = CurriculumState(0, tr.env_steps, len(tr.outcomes), tr.reward_total)
        self.state.history.append(StageRecord(0, st.name, st.env, tr.env_steps, start_wall_s=tr.wall_s))
        self.state.branched_from = f"{source} at env step {tr.env_steps}"
        tr.switch_envs(st.env, self.cur.stage_kwargs(st))
        log.info("starting from %s", self.state.branched_from)

    def _save_state(self) -> None:
        self.trainer.extra["curriculum"] = to_dict(self.state)
        summary = {"stages": [to_dict(h) for h in self.state.history], "done": self.state.done}
        summary["branched_from"] = self.state.branched_from
        summary["init_from"] = self.state.init_from
        _write_json(self.logdir / STATE, summary)
        st = self.cur.stages[min(self.state.stage_index, len(self.cur.stages) - 1)]
        progress = {
            "stage": st.name,
            "stage_index": self.state.stage_index,
            "stages": len(self.cur.stages),
            "env_steps": self.trainer.env_steps,
            "episodes": self.trainer.episodes,
            "last_return": self.trainer.log.last_return,
            "done": self.state.done,
            "updated_unix": time.time(),
        }
        _write_json(self.logdir / PROGRESS, progress)

    def _stage_done(self) -> bool:
        """Asked by the trainer after every log line: log the reward, save the state, test the criterion."""
        tr, state = self.trainer, self.state
        st = self.cur.stages[state.stage_index]
        stage_steps = tr.env_steps - state.stage_start_steps
        state.reward_log.append((stage_steps, tr.reward_total - state.reward0))
        self._reason = criterion_met(st.advance, tr.outcomes[state.outcome0 :], state.reward_log, stage_steps)
        self._save_state()
        return self._reason is not None

    def run(self) -> dict:
        tr, cur, state = self.trainer, self.cur, self.state
        with StopRequest() as stop:
            while not state.done and not stop:
                st = cur.stages[state.stage_index]
                tr.tags = {"stage": st.name, "stage_index": state.stage_index}
                # The runner is made only by an entry point, and the cores the learner may use
                # change with the stage's environments, so the thread count is set here.
                torch.set_num_threads(self.learner_threads(st))
                tr.set_guide(st.guide)
                self._reason = None
                self._save_state()
                tr.run(until_steps=state.stage_start_steps + st.max_steps, stop=stop, done=self._stage_done)
                if stop:
                    break
                self._advance(self._reason or f"step cap of {st.max_steps:,} env steps")
            self._save_state()
            if not stop:  # a stopped trainer has just saved, with this state (a second save of
                tr.save()  # the replay would take another minute)
        tr.close()
        return {
            "env_steps": tr.env_steps,
            "stage_index": state.stage_index,
            "done": state.done,
            "stopped": stop.signal_name,
        }

    def learner_threads(self, st: Stage) -> int:
        """The learner's torch threads in stage ``st``: its own ``learner_threads``, else the
        train preset's ``threads``."""
        return st.learner_threads or self.trainer.tcfg.threads

    def _advance(self, reason: str) -> None:
        tr, cur, state = self.trainer, self.cur, self.state
        i = state.stage_index
        st = cur.stages[i]
        rec = state.history[-1]
        rec.end_steps, rec.reason, rec.end_wall_s = tr.env_steps, reason, tr.wall_s
        log.info("stage %d (%s) ends at env step %d: %s", i, st.name, tr.env_steps, reason)
        export_policy(
            tr.agent,
            self.logdir / "policies" / f"{i}_{st.name}.pt",
            meta={"stage": st.name, "env_steps": tr.env_steps},
        )
        state.stage_index = i + 1
        state.stage_start_steps, state.outcome0, state.reward0 = (
            tr.env_steps,
            len(tr.outcomes),
            tr.reward_total,
        )
        state.reward_log = []
        if state.stage_index >= len(cur.stages):
            state.done = True
        else:
            nxt = cur.stages[state.stage_index]
            state.history.append(
                StageRecord(state.stage_index, nxt.name, nxt.env, tr.env_steps, start_wall_s=tr.wall_s)
            )
            tr.switch_envs(nxt.env, cur.stage_kwargs(nxt))
        self._save_state()
        tr.save()
        if st.branch:
            link_state(self.logdir, self.logdir / BRANCHES / f"{i}_{st.name}")
