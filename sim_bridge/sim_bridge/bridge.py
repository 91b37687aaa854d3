"""The bridge node: N dm_control environments driven by actions from DDS topics.

Protocol (see ARCHITECTURE.md and msgs/msg/*.msg): the bridge publishes its EnvSpec latched, then,
once a learner is present, an Observation per env after each reset. It steps env ``env_id`` only
when the Action for exactly the (episode, step) that env waits in arrives, and publishes the
Transition; a finished episode is followed by a reset and a new Observation.

A learner is present while at least one Action writer and one Observation and one Transition
reader are matched. Without a learner the bridge pauses (nothing is stepped, no timeouts run). When
a learner appears (presence begins, or a new Action writer matches while the old one still counts
as matched because DDS has not yet noticed it died), every env that has not yet been answered in
its current episode re-publishes its Observation, and every env in the middle of an episode starts
a new one (a restarted learner cannot know where the old one stopped). So a learner restart
resumes cleanly.

Action timeout (``action_timeout_s``, while a learner is present): the fallback is
``hold`` (apply the last action applied to this env; zero clipped to the bounds before the first),
``zero`` (zero clipped to the bounds), or ``wait`` (step nothing, keep waiting). ``hold`` and
``zero`` publish the Transition with ``fallback_action = true``. Every expiry is counted.

Several bridges may share a domain with disjoint env id ranges; each reads the others' EnvSpecs
and ignores (counts, without a warning) actions for their envs.

Rejected actions are counted by reason and never step anything: unknown env id, wrong length,
non-finite values, stale (not the (episode, step) the env waits in). The first failing reason counts.

Stopping (``request_stop``, SIGINT/SIGTERM in the CLI): envs whose awaited action arrives within
``stop_grace_s`` are stepped once more and that Transition is marked truncated; nothing is reset
afterwards, and the writers get a bounded time to deliver what was published.
"""

import dataclasses
import logging
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import msgs
from .envs import Env, TaskSpec
from .transport import Qos, Transport

log = logging.getLogger("sim_bridge")

TOPIC_ENV_SPEC = "/sac_eo/env_spec"
TOPIC_OBSERVATION = "/sac_eo/observation"
TOPIC_TRANSITION = "/sac_eo/transition"
TOPIC_ACTION = "/sac_eo/action"

FALLBACKS = ("hold", "zero", "wait")
PRESENCE_POLL_S = 0.1


@dataclass
class BridgeConfig:
    task: str
    num_envs: int = 1
    seed: int = 0
    first_env_id: int = 0
    action_timeout_s: float = 5.0
    fallback: str = "hold"
    stop_grace_s: float = 0.5
    bridge_id: str = field(default_factory=lambda: uuid.uuid4().hex)

    def __post_init__(self):
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACKS)}, got {self.fallback!r}")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {self.num_envs}")
        if self.action_timeout_s <= 0:
            raise ValueError(f"action_timeout_s must be positive, got {self.action_timeout_s}")


@dataclass
class Counters:
    steps: int = 0
    episodes_finished: int = 0
    rejected_unknown_env: int = 0
    rejected_wrong_size: int = 0
    rejected_non_finite: int = 0
    rejected_stale: int = 0
    # Actions for envs of another bridge on the same domain (known from its EnvSpec): not ours.
    ignored_other_bridge: int = 0
    timeouts: int = 0
    fallback_steps: int = 0
    learner_arrivals: int = 0
    restarted_episodes: int = 0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def seed_of(base_seed: int, env_id: int) -> int:
    """Each env's own seed; env ids are globally unique, so seeds are too across bridges."""
    return base_seed + env_id


class EnvSlot:
    """One environment and the protocol state it is in."""

    def __init__(self, env_id: int, env: Env):
        self.env_id = env_id
        self.env = env
        self.episode = -1  # no episode started yet
        self.step = 0
        self.observation: np.ndarray | None = None
        self.last_action = env.clip(np.zeros(env.spec.action_size))
        self.waiting_since = 0.0
        self.timed_out = False
        self.stopped = False

    def start_episode(self) -> None:
        self.episode += 1
        self.step = 0
        self.observation = self.env.reset()


class Bridge:
    def __init__(
        self,
        config: BridgeConfig,
        transport: Transport,
        clock_ns: Callable[[], int] = time.time_ns,
        echo: Callable[[dict], None] | None = None,
    ):
        self.config = config
        self.counters = Counters()
        self._transport = transport
        self._clock_ns = clock_ns
        self._echo = echo
        self.slots = [
            EnvSlot(env_id, Env(config.task, seed_of(config.seed, env_id)))
            for env_id in range(config.first_env_id, config.first_env_id + config.num_envs)
        ]
        self.spec: TaskSpec = self.slots[0].env.spec
        self._zero_action = self.slots[0].env.clip(np.zeros(self.spec.action_size))
        self._spec_pub = transport.publisher(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED)
        self._observation_pub = transport.publisher(TOPIC_OBSERVATION, msgs.Observation, Qos.STREAM)
        self._transition_pub = transport.publisher(TOPIC_TRANSITION, msgs.Transition, Qos.STREAM)
        self._action_sub = transport.subscription(TOPIC_ACTION, msgs.Action, Qos.STREAM)
        self._spec_sub = transport.subscription(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED)
        # Env id ranges of the other bridges on this domain, by bridge id.
        self._other_bridges: dict[str, range] = {}
        self._learner_present = False
        self._presence_checked_at = -1.0
        self._action_writers_seen = 0
        self._stop_requested_at: float | None = None
        self._last_warning: dict[str, float] = {}
        self._publish(self._spec_pub, TOPIC_ENV_SPEC, self.env_spec_message())

    # -- messages -------------------------------------------------------------------------------

    def _header(self) -> msgs.Header:
        return msgs.header_at(self._clock_ns())

    def env_spec_message(self) -> msgs.EnvSpec:
        spec = self.spec
        return msgs.EnvSpec(
            header=self._header(),
            bridge_id=self.config.bridge_id,
            task=spec.task,
            first_env_id=self.config.first_env_id,
            num_envs=self.config.num_envs,
            observation_size=spec.observation_size,
            observation_names=list(spec.observation_names),
            action_size=spec.action_size,
            action_low=spec.action_low.tolist(),
            action_high=spec.action_high.tolist(),
            episode_length=spec.episode_length,
            control_timestep=spec.control_timestep,
            seed=self.config.seed,
        )

    def _publish(self, publisher, topic: str, message) -> None:
        publisher.publish(message)
        if self._echo is not None:
            self._echo({"topic": topic, "sent": msgs.to_dict(message)})

    def _publish_observation(self, slot: EnvSlot) -> None:
        self._publish(
            self._observation_pub,
            TOPIC_OBSERVATION,
            msgs.Observation(
                header=self._header(),
                env_id=slot.env_id,
                episode=slot.episode,
                observation=slot.observation,
            ),
        )
        slot.waiting_since = time.monotonic()
        slot.timed_out = False

    # -- stepping -------------------------------------------------------------------------------

    def _step(self, slot: EnvSlot, action: np.ndarray, fallback: bool) -> None:
        truncate_now = self._stop_requested_at is not None
        result = slot.env.step(action)
        self.counters.steps += 1
        self.counters.fallback_steps += fallback
        truncated = result.truncated or (truncate_now and not result.terminal)
        self._publish(
            self._transition_pub,
            TOPIC_TRANSITION,
            msgs.Transition(
                header=self._header(),
                env_id=slot.env_id,
                episode=slot.episode,
                step=slot.step,
                observation=slot.observation,
                action=action,
                reward=result.reward,
                next_observation=result.observation,
                terminal=result.terminal,
                truncated=truncated,
                fallback_action=fallback,
            ),
        )
        slot.last_action = action
        self.counters.episodes_finished += result.terminal or truncated
        if truncate_now:
            slot.stopped = True
        elif result.terminal or result.truncated:
            slot.start_episode()
            self._publish_observation(slot)
        else:
            slot.step += 1
            slot.observation = result.observation
            slot.waiting_since = time.monotonic()
            slot.timed_out = False

    def _warn(self, reason: str, text: str) -> None:
        # One line per reason and second: a flood of bad actions must not flood the log.
        now = time.monotonic()
        if now - self._last_warning.get(reason, -1.0) >= 1.0:
            self._last_warning[reason] = now
            log.warning("rejected action (%s): %s [counters: %s]", reason, text, self.counters.as_dict())

    def handle_action(self, message: msgs.Action) -> bool:
        """Applies the action if it is valid and awaited; returns whether it stepped an env."""
        index = message.env_id - self.config.first_env_id
        if not 0 <= index < len(self.slots):
            if any(message.env_id in envs for envs in self._other_bridges.values()):
                self.counters.ignored_other_bridge += 1
                return False
            self.counters.rejected_unknown_env += 1
            self._warn("unknown_env", f"env_id {message.env_id} is not one of this bridge's envs")
            return False
        slot = self.slots[index]
        if len(message.action) != self.spec.action_size:
            self.counters.rejected_wrong_size += 1
            self._warn(
                "wrong_size",
                f"env {message.env_id}: action has {len(message.action)} values, expected "
                f"{self.spec.action_size}",
            )
            return False
        action = np.asarray(message.action, dtype=np.float64)
        if not np.all(np.isfinite(action)):
            self.counters.rejected_non_finite += 1
            self._warn("non_finite", f"env {message.env_id}: action {message.action} is not finite")
            return False
        if slot.stopped or slot.episode < 0 or (message.episode, message.step) != (slot.episode, slot.step):
            self.counters.rejected_stale += 1
            self._warn(
                "stale",
                f"env {message.env_id}: action for episode {message.episode} step {message.step}, "
                f"waiting for episode {slot.episode} step {slot.step}",
            )
            return False
        self._step(slot, slot.env.clip(action), fallback=False)
        return True

    def _handle_timeouts(self, now: float) -> None:
        for slot in self.slots:
            if slot.stopped or slot.timed_out or now - slot.waiting_since < self.config.action_timeout_s:
                continue
            self.counters.timeouts += 1
            if self.config.fallback == "wait":
                # Counted once per awaited step; the env keeps waiting.
                slot.timed_out = True
                continue
            action = slot.last_action if self.config.fallback == "hold" else self._zero_action
            self._step(slot, action, fallback=True)

    # -- learner presence -----------------------------------------------------------------------

    def learner_present(self) -> bool:
        return (
            self._action_sub.publisher_count() > 0
            and self._observation_pub.subscriber_count() > 0
            and self._transition_pub.subscriber_count() > 0
        )

    def _on_learner_arrived(self) -> None:
        self.counters.learner_arrivals += 1
        for slot in self.slots:
            if slot.stopped:
                continue
            if slot.step > 0:
                self.counters.restarted_episodes += 1
            if slot.episode < 0 or slot.step > 0:
                slot.start_episode()
            self._publish_observation(slot)
        log.info("learner present: %d envs published their observation", len(self.slots))

    # -- main loop ------------------------------------------------------------------------------

    def request_stop(self) -> None:
        if self._stop_requested_at is None:
            self._stop_requested_at = time.monotonic()

    @property
    def stopping(self) -> bool:
        return self._stop_requested_at is not None

    def spin_once(self, max_wait_s: float = 0.05) -> None:
        now = time.monotonic()
        # Matched counts cost a few DDS calls: polling them a few times a second is enough.
        if now - self._presence_checked_at >= PRESENCE_POLL_S:
            self._presence_checked_at = now
            self._update_presence()
        if self._learner_present and not self.stopping:
            deadline = min(
                (s.waiting_since + self.config.action_timeout_s for s in self.slots if not s.timed_out),
                default=now + max_wait_s,
            )
            max_wait_s = min(max_wait_s, max(0.0, deadline - now))
        self._note_other_bridges()
        # Under load actions are already queued: look before paying for a wait.
        actions = self._action_sub.take()
        if not actions:
            self._transport.wait(max_wait_s)
            actions = self._action_sub.take()
        for message in actions:
            accepted = self.handle_action(message)
            if self._echo is not None:
                self._echo({"topic": TOPIC_ACTION, "msg": msgs.to_dict(message), "accepted": accepted})
        if self._learner_present and not self.stopping:
            self._handle_timeouts(time.monotonic())

    def _note_other_bridges(self) -> None:
        own = range(self.config.first_env_id, self.config.first_env_id + self.config.num_envs)
        for spec in self._spec_sub.take():
            if spec.bridge_id == self.config.bridge_id:
                continue
            envs = range(spec.first_env_id, spec.first_env_id + spec.num_envs)
            if envs.start < own.stop and own.start < envs.stop:
                log.warning(
                    "bridge %s on this domain also claims env ids %d..%d (ours: %d..%d)",
                    spec.bridge_id,
                    envs.start,
                    envs.stop - 1,
                    own.start,
                    own.stop - 1,
                )
            self._other_bridges[spec.bridge_id] = envs

    def _update_presence(self) -> None:
        present = self.learner_present()
        # A new Action writer is a learner (re)start even if the old one is not yet timed out by DDS.
        writers_seen = self._action_sub.publishers_seen()
        new_writer = writers_seen > self._action_writers_seen
        self._action_writers_seen = writers_seen
        if present and (new_writer or not self._learner_present) and not self.stopping:
            self._on_learner_arrived()
        elif not present and self._learner_present:
            log.info("learner gone: pausing")
        self._learner_present = present

    def finished_stopping(self) -> bool:
        if self._stop_requested_at is None:
            return False
        all_answered = all(s.stopped or s.episode < 0 for s in self.slots)
        return all_answered or time.monotonic() - self._stop_requested_at >= self.config.stop_grace_s

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> Counters:
        while not self.finished_stopping():
            if should_stop():
                self.request_stop()
            self.spin_once()
        for slot in self.slots:
            slot.stopped = True
        self._transport.flush(timeout_s=1.0)
        return self.counters
