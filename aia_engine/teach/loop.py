"""The round loop (the paper's Fig. 1), resumable at any point from the session journal.

demonstrations -> BC pre-training (round 0, on the demonstrations standardised as the method
standardises all of its data) -> evaluation (these three taken from the work cache,
aia_engine/policy/cache.py, when the same inputs were done before) -> for each round: K teaching
episodes, each saved and journaled the moment it ends -> process, weight and aggregate
everything so far -> fine-tune the previous round's policy -> evaluate -> next round.
Each evaluation keeps its first few episodes, at half the frame rate, in the session for review
(``evals/round_NN/``, docs/format.md).

Every step is skipped when the journal says it was done, so a run killed at any moment and
resumed finishes the same session without losing or repeating a journaled episode. Seeds are
fixed by position (demonstration i, teaching episode k of round r), so an episode that was cut
short is replayed on the same scene.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.episode import EpisodeFileError, load_episode, save_episode
from aia_engine.data.partial_evaluation import PartialEvaluation, checkpoint_digest, load_partial
from aia_engine.data.lock import SessionLock
from aia_engine.data.seeds import eval_seed, teach_seed
from aia_engine.data.safe_paths import make_directories_inside
from aia_engine.data.session import KEPT_EVAL_EPISODES, KEPT_EVAL_EVERY, Session
from aia_engine.policy import cache as work_cache
from aia_engine.policy.actor import PolicyActor
from aia_engine.policy.checkpoint import CheckpointError, clone_policy, load_checkpoint, save_checkpoint
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.evaluate import EpisodeOutcome, EvalReport, evaluate
from aia_engine.policy.fit import fit_policy
from aia_engine.policy.resume import Resume
from aia_engine.tasks.env import TaskEnv
from aia_engine.tasks.registry import task_class
from aia_engine.teach.demos import record_oracle_episode
from aia_engine.teach.methods import method as method_named
from aia_engine.teach.processing import FeedbackCounts, build_training_set, pretraining_set
from aia_engine.teach.rollout import StepRecord, run_teaching_episode
from aia_engine.teach.teacher import Teacher

DEMO_SEED_STRIDE = 10_000  # demonstration i of a session with seed S uses env seed S * 10000 + i


@dataclass
class Progress:
    """Callbacks a front end may set; all optional.

    ``phase(name, round, total)`` announces a part of the session: ``demos`` (total
    demonstrations), ``training`` (epochs), ``evaluating`` (episodes), ``teaching`` (episodes).
    ``demo_recorded(done, total)`` follows the ``demos`` phase at once with the count already
    recorded (a resumed session has some), then after each demonstration.
    A callback that raises stops the session there; the journal keeps everything saved so far,
    so a later resume carries on.
    """

    message: Callable[[str], None] = lambda text: None
    phase: Callable[[str, int, int], None] = lambda name, round_, total: None
    demo_recorded: Callable[[int, int], None] = lambda done, total: None
    episode_start: Callable[[int, int], None] = lambda round_, index: None
    episode_step: Callable[[StepRecord], None] | None = None
    episode_done: Callable[[int, int, dict], None] = lambda round_, index, summary: None
    train_epoch: Callable[[int, int, float, float | None], None] = lambda round_, epoch, loss, val: None
    eval_episode: Callable[[int, int], None] = lambda round_, done: None
    round_done: Callable[[int, dict], None] = lambda round_, record: None


def demo_seed(session_seed: int, index: int) -> int:
    return session_seed * DEMO_SEED_STRIDE + index


def episode_summary(episode) -> dict:
    counts = FeedbackCounts.of(episode)
    return {
        "seed": int(episode.seed),
        "success": bool(episode.success),
        "length": episode.length,
        "stages": episode.stages_reached.astype(int).tolist(),
        "interventions": int(episode.info.get("interventions", 0)),
        **counts.as_dict(),
    }


@dataclass(frozen=True)
class Resources:
    """How much of the machine a session may use; not part of the session.

    Evaluation gives the same outcomes with any number of workers; the training threads change
    only the order of floating-point sums. A sweep running several sessions side by side gives
    each one thread and as many evaluation workers as its share of the cores.
    """

    train_threads: int = TrainConfig.threads
    eval_workers: int | None = None  # None: the session's own ``eval_workers``


def run_session(
    session: Session, teacher: Teacher, progress: Progress | None = None,
    scene_camera: bool = False, resources: Resources = Resources(),
) -> None:
    """Run (or resume) ``session`` to its end.

    ``scene_camera`` renders the scene view during teaching episodes (an operator needs it to
    steer) and saves it in their files, for the review screen's playback; demonstrations are
    recorded without it either way, so their files do not change.
    """
    progress = progress or Progress()
    spec = session.spec
    method = method_named(spec.method)
    with SessionLock(session.path):
        if session.journal.repair():
            progress.message("cut a torn last line off the journal (an event that was never committed)")
        state = session.state()
        if state.finished:
            progress.message("the session is already finished")
            return
        env = teach_env = TaskEnv(spec.task)
        try:
            if scene_camera:
                teach_env = TaskEnv(spec.task, scene_camera=True)
            _demonstrations(session, env, state, progress)
            if 0 not in state.trained:
                _pretrain(session, method, progress, resources)
            if 0 not in state.evaluated:
                _evaluate(session, 0, progress, resources)
            rounds = spec.rounds if method.protocol != "none" else 0
            for r in range(1, rounds + 1):
                state = session.state()
                actor = PolicyActor(load_checkpoint(session.checkpoint_path(r - 1)))
                progress.phase("teaching", r, spec.episodes_per_round)
                for k in range(spec.episodes_per_round):
                    if (r, k) in state.episodes:
                        continue
                    seed = teach_seed(spec.seed, (r - 1) * spec.episodes_per_round + k)
                    progress.episode_start(r, k)
                    episode = run_teaching_episode(
                        teach_env, actor, teacher, seed, method.protocol,
                        scene_frames=scene_camera, on_step=progress.episode_step,
                    )
                    episode.info["round"] = r
                    path = session.episode_path(r, k)
                    save_episode(episode, path)
                    summary = episode_summary(episode)
                    session.journal.append("episode_saved", round=r, index=k, file=str(path.relative_to(session.path)), **summary)
                    progress.episode_done(r, k, summary)
                if r not in session.state().trained:
                    _finetune(session, r, method, progress, resources)
                if r not in session.state().evaluated:
                    _evaluate(session, r, progress, resources)
            session.journal.append("finished")
        finally:
            env.close()
            if teach_env is not env:
                teach_env.close()


def _demonstrations(session: Session, env: TaskEnv, state, progress: Progress) -> None:
    spec = session.spec
    if len(state.demos) >= spec.initial_demos:
        return
    progress.phase("demos", 0, spec.initial_demos)
    done = len(state.demos)
    progress.demo_recorded(done, spec.initial_demos)
    cache = work_cache.WorkCache("demonstrations")
    for i in range(spec.initial_demos):
        if i in state.demos:
            continue
        path = session.demo_path(i)
        determinants = work_cache.demonstration_determinants(spec.task, spec.seed, i, spec.initial_demos)
        key = work_cache.digest(determinants)
        started = time.monotonic()
        cached = _cached_demo(cache, key, path, progress)
        if cached is not None:
            seed, length = cached
            how = "taken from the cache"
        else:
            seed, attempt = demo_seed(spec.seed, i), 0
            episode = record_oracle_episode(env, seed)
            while not episode.success:  # an oracle failure is not a demonstration; take the next scene
                attempt += 1
                seed = demo_seed(spec.seed, i) + attempt * spec.initial_demos
                episode = record_oracle_episode(env, seed)
            save_episode(episode, path)
            seed, length, how = int(seed), episode.length, "recorded"
            cache.put(key, path.read_bytes(), "npz", {"seed": seed, "length": length}, determinants)
        session.journal.append(
            "demo_saved", index=i, file=str(path.relative_to(session.path)), seed=seed, length=length,
            from_cache=cached is not None, cache_key=key, seconds=round(time.monotonic() - started, 2),
        )
        done += 1
        progress.message(f"demonstration {i + 1}/{spec.initial_demos} {how}")
        progress.demo_recorded(done, spec.initial_demos)


def _cached_demo(cache: work_cache.WorkCache, key: str, path, progress: Progress) -> tuple[int, int] | None:
    """Copy the cached demonstration ``key`` to ``path`` (checked by hash, then read back as
    an episode); its seed and length, or None when there is none usable."""
    found = cache.get(key)
    if found.problem:
        progress.message(f"ignored the cached demonstration {key[:12]}: {found.problem}; recording it again")
    if found.entry is None:
        return None
    write_bytes_atomic(path, found.entry.data)
    try:
        episode = load_episode(path)
    except EpisodeFileError as exc:
        progress.message(f"ignored the cached demonstration {key[:12]}: {exc.problem}; recording it again")
        return None
    return int(episode.seed), episode.length


def _load_demos(session: Session) -> list:
    return [load_episode(session.demo_path(i)) for i in range(session.spec.initial_demos)]


def _pretrain(session: Session, method, progress: Progress, resources: Resources) -> None:
    """BC on the demonstrations, standardised as the method standardises all of its data;
    a checkpoint trained before on the same inputs is copied from the cache instead."""
    spec = session.spec
    recorded = _load_demos(session)
    batches = max(1, int(np.ceil(len(recorded) / TrainConfig().batch_size)))
    epochs = max(1, int(np.ceil(spec.pretrain_updates / batches)))
    config = TrainConfig(epochs=epochs, seed=spec.seed, threads=resources.train_threads)
    determinants = work_cache.pretraining_determinants(
        recorded, spec.task, method.pretraining, config.as_dict(), spec.pretrain_updates
    )
    key = work_cache.digest(determinants)
    cache = work_cache.WorkCache("pretraining")
    if _cached_pretraining(session, cache, key, progress):
        return
    demos, weights = pretraining_set(recorded, method)
    progress.message(
        f"pre-training on {len(demos)} demonstrations, standardised {method.standardisation_label()} "
        f"({epochs} epochs)"
    )
    progress.phase("training", 0, epochs)
    resume = Resume(session.training_state_path(0), key)
    if resume.path.is_file():
        progress.message(f"pre-training goes on from where it stopped ({resume.path.name})")
    try:
        checkpoint, report = _fit_pretraining(session, demos, weights, config, progress, resume)
    except CheckpointError as exc:
        progress.message(f"ignored the kept state of a stopped pre-training: {exc.problem}; training from the start")
        resume.path.unlink()
        checkpoint, report = _fit_pretraining(session, demos, weights, config, progress, resume)
    path = session.checkpoint_path(0)
    save_checkpoint(checkpoint, path)
    figures = {
        "seconds": round(report.seconds, 2), "epochs": epochs, "train_loss": report.train_loss[-1],
        "val_loss": report.val_loss[-1] if report.val_loss else None,
    }
    cache.put(key, path.read_bytes(), "safetensors", {**figures, "session": session.path.name}, determinants)
    session.journal.append(
        "trained", round=0, checkpoint=str(path.relative_to(session.path)), **figures,
        from_cache=False, cache_key=key,
    )
    resume.path.unlink(missing_ok=True)


def _fit_pretraining(session: Session, demos, weights, config: TrainConfig, progress: Progress, resume: Resume):
    return fit_policy(
        demos, config, weights=weights, val_fraction=0.0,
        progress=lambda e, loss, val: progress.train_epoch(0, e, loss, val),
        info={"round": 0, "session": session.path.name}, resume=resume,
    )


def _cached_pretraining(session: Session, cache: work_cache.WorkCache, key: str, progress: Progress) -> bool:
    """Round 0 from the cache entry ``key``, if there is a sound one: its bytes checked by hash,
    then loaded as a checkpoint (safetensors, its own weight checksum checked), written into
    the session as its own copy and journaled with the key."""
    found = cache.get(key)
    if found.problem:
        progress.message(f"ignored the cached pre-training {key[:12]}: {found.problem}; training again")
    if found.entry is None:
        return False
    t0 = time.perf_counter()
    path = session.checkpoint_path(0)
    write_bytes_atomic(path, found.entry.data)
    try:
        checkpoint = load_checkpoint(path)
    except CheckpointError as exc:
        progress.message(f"ignored the cached pre-training {key[:12]}: {exc.problem}; training again")
        return False
    checkpoint.info.update(session=session.path.name, pretraining_cache_key=key)
    save_checkpoint(checkpoint, path)  # the same tensors, this session's name in the header
    meta = found.entry.meta
    progress.message(
        f"pre-training taken from the cache (key {key[:12]}, trained in {meta.get('seconds', 0):.0f} s "
        f"by session {meta.get('session', '?')})"
    )
    session.journal.append(
        "trained", round=0, checkpoint=str(path.relative_to(session.path)),
        seconds=round(time.perf_counter() - t0, 2), epochs=meta.get("epochs"), train_loss=meta.get("train_loss"),
        val_loss=meta.get("val_loss"), from_cache=True, cache_key=key, trained_seconds=meta.get("seconds"),
    )
    return True


def _finetune(
    session: Session, round_: int, method, progress: Progress, resources: Resources
) -> None:
    spec = session.spec
    previous = load_checkpoint(session.checkpoint_path(round_ - 1))
    demos = _load_demos(session)
    teaching = [
        load_episode(session.episode_path(r, k))
        for r in range(1, round_ + 1)
        for k in range(spec.episodes_per_round)
    ]
    training = build_training_set(demos, teaching, method)
    config = TrainConfig(
        epochs=spec.finetune_epochs, seed=spec.seed + round_, threads=resources.train_threads
    )
    progress.message(
        f"round {round_}: fine-tuning on {len(training.episodes)} episodes, alpha {training.alpha:.2f}"
    )
    progress.phase("training", round_, config.epochs)
    t0 = time.perf_counter()
    checkpoint, report = fit_policy(
        training.episodes, config, weights=training.weights, init=clone_policy(previous.policy),
        norms=(previous.proprio_norm, previous.action_norm), val_fraction=0.0,
        progress=lambda e, loss, val: progress.train_epoch(round_, e, loss, val),
        info={"round": round_, "session": session.path.name},
    )
    path = session.checkpoint_path(round_)
    save_checkpoint(checkpoint, path)
    session.journal.append(
        "trained", round=round_, checkpoint=str(path.relative_to(session.path)),
        seconds=round(time.perf_counter() - t0, 2), epochs=config.epochs, alpha=training.alpha,
        counts=training.counts.as_dict(), train_loss=report.train_loss[-1],
        val_loss=report.val_loss[-1] if report.val_loss else None,
    )


def _evaluate(session: Session, round_: int, progress: Progress, resources: Resources) -> None:
    """Evaluate a round's checkpoint, keeping its first episodes for review; round 0's (the same
    policy in every session of the same demonstrations and settings) is taken from the cache,
    kept episodes too, when it was evaluated before. An evaluation stopped part-way goes on
    from its next episode (aia_engine.data.partial_evaluation)."""
    spec = session.spec
    checkpoint = session.checkpoint_path(round_)
    policy = load_checkpoint(checkpoint)
    cache, determinants = work_cache.WorkCache("evaluations"), None
    keep = min(KEPT_EVAL_EPISODES, spec.eval_episodes)
    if round_ == 0:
        determinants = work_cache.evaluation_determinants(policy, spec.task, spec.eval_episodes, spec.seed)
        if _cached_evaluation(session, cache, determinants, keep, policy, progress):
            return
    stage_names = list(task_class(spec.task).stage_names)
    partial = _partial_evaluation(session, round_, keep, len(stage_names), progress)
    done = [partial.done]

    def keep_outcome(index: int, outcome: EpisodeOutcome, episode, seconds: float) -> None:
        if episode is not None:  # its file first: an outcome on record has its kept episode on disk
            _save_kept(session, round_, [episode], determinants)
        partial.add(asdict(outcome), seconds)

    def tick(_):
        done[0] += 1
        progress.eval_episode(round_, done[0])

    progress.message(f"round {round_}: evaluating on {spec.eval_episodes} held-out episodes")
    progress.phase("evaluating", round_, spec.eval_episodes)
    if partial.done:
        progress.message(f"round {round_}: evaluation goes on from episode {partial.done + 1} of "
                         f"{spec.eval_episodes} (the first {partial.done} were evaluated before it stopped)")
        progress.eval_episode(round_, partial.done)
    workers = resources.eval_workers or spec.eval_workers
    if partial.done < spec.eval_episodes:
        workers = evaluate(
            spec.task, checkpoint, spec.eval_episodes, seed=spec.seed, workers=workers,
            exclude_seeds=policy.training_seeds, progress=tick, keep=keep, keep_every=KEPT_EVAL_EVERY,
            only=range(partial.done, spec.eval_episodes), record=keep_outcome,
        ).workers
    report = EvalReport(spec.task, stage_names, [EpisodeOutcome(**o) for o in partial.outcomes],
                        partial.seconds, workers)
    record = report.as_dict()
    path = session.eval_path(round_)
    data = (json.dumps(record, indent=2) + "\n").encode()
    write_bytes_atomic(path, data)
    cached = {}
    if determinants is not None:
        key = work_cache.digest(determinants)
        cache.put(key, data, "json", {"session": session.path.name}, determinants)
        cached = {"from_cache": False, "cache_key": key}
    partial.remove()
    summary = {k: record[k] for k in ("success_rate", "interval95", "stage_rates", "mean_length", "seconds")}
    session.journal.append(
        "evaluated", round=round_, file=str(path.relative_to(session.path)), **summary, **cached,
        kept_episodes=keep,
    )
    progress.round_done(round_, summary)


def _partial_evaluation(session: Session, round_: int, keep: int, stage_count: int,
                        progress: Progress) -> PartialEvaluation:
    """What an evaluation of this round's checkpoint did before it stopped, if anything, with
    the kept episodes it names still on disk; else an empty start."""
    spec = session.spec
    identity = {"checkpoint_sha256": checkpoint_digest(session.checkpoint_path(round_)), "task": spec.task,
                "episodes": spec.eval_episodes, "seed": spec.seed, "keep": keep, "keep_every": KEPT_EVAL_EVERY}
    seeds = [eval_seed(spec.seed, i) for i in range(spec.eval_episodes)]
    path = session.partial_eval_path(round_)
    partial, problem = load_partial(path, identity, seeds, stage_count)
    for index in range(min(keep, partial.done)):
        try:
            load_episode(session.kept_eval_path(round_, index))
        except EpisodeFileError as exc:
            partial, problem = PartialEvaluation(path, identity, stage_count), exc.problem
            break
    if problem:
        progress.message(f"round {round_}: ignored what a stopped evaluation left: {problem}; "
                         "evaluating from the first episode")
    return partial


def _save_kept(session: Session, round_: int, episodes: list, determinants: dict | None) -> None:
    """Write a round's kept evaluation episodes into the session (before the evaluation's journal
    event, which commits them), and into the cache where the evaluation is cached."""
    if episodes:
        make_directories_inside(session.path, session.kept_eval_path(round_, 0).parent)
    cache = work_cache.WorkCache("evaluation_episodes")
    for episode in episodes:
        index = episode.info["evaluation"]["index"]
        episode.info["round"] = round_
        path = session.kept_eval_path(round_, index)
        save_episode(episode, path)
        if determinants is not None:
            kept = work_cache.kept_episode_determinants(determinants, index, KEPT_EVAL_EVERY)
            cache.put(work_cache.digest(kept), path.read_bytes(), "npz", {"session": session.path.name}, kept)


def _cached_evaluation(
    session: Session, cache: work_cache.WorkCache, determinants: dict, keep: int, policy, progress: Progress
) -> bool:
    """Round 0's evaluation from the cache, if there is a sound entry (checked by hash, then read
    as an evaluation record of the session's task and episode count), with its kept episodes:
    each from its own entry, or, where that is missing or damaged, run again alone (and its
    outcome checked against the record's)."""
    key = work_cache.digest(determinants)
    found = cache.get(key)
    problem = found.problem
    record = None
    if found.entry is not None:
        try:
            record = json.loads(found.entry.data)
            summary = {k: record[k] for k in ("success_rate", "interval95", "stage_rates", "mean_length", "seconds")}
            if record["task"] != session.spec.task or record["episodes"] != session.spec.eval_episodes:
                raise ValueError
            outcomes = [dict(record["outcomes"][i]) for i in range(keep)]
        except (ValueError, KeyError, TypeError, IndexError):
            problem, record = "it is not an evaluation of this task and episode count", None
    if problem:
        progress.message(f"ignored the cached evaluation {key[:12]}: {problem}; evaluating again")
    if record is None:
        return False
    t0 = time.perf_counter()
    if not _cached_kept(session, determinants, outcomes, policy, progress):
        return False
    path = session.eval_path(0)
    write_bytes_atomic(path, found.entry.data)
    progress.message(
        f"round 0: evaluation on {record['episodes']} held-out episodes taken from the cache (key {key[:12]}, "
        f"evaluated by session {found.entry.meta.get('session', '?')})"
    )
    summary["seconds"] = round(time.perf_counter() - t0, 2)  # this session's time; the record keeps the original
    session.partial_eval_path(0).unlink(missing_ok=True)  # what a stopped evaluation left is not needed now
    session.journal.append(
        "evaluated", round=0, file=str(path.relative_to(session.path)), **summary, from_cache=True, cache_key=key,
        evaluated_seconds=record["seconds"], kept_episodes=len(outcomes),
    )
    progress.round_done(0, summary)
    return True


def _cached_kept(session: Session, determinants: dict, outcomes: list[dict], policy, progress: Progress) -> bool:
    """Round 0's kept evaluation episodes into the session: from the cache, or run again alone
    where an entry is missing or damaged. False (evaluate the round again) when an episode run
    again does not end as the cached record says it did."""
    cache = work_cache.WorkCache("evaluation_episodes")
    if outcomes:
        make_directories_inside(session.path, session.kept_eval_path(0, 0).parent)
    missing = []
    for index in range(len(outcomes)):
        kept = work_cache.kept_episode_determinants(determinants, index, KEPT_EVAL_EVERY)
        key = work_cache.digest(kept)
        found = cache.get(key)
        if found.problem:
            progress.message(f"ignored the cached evaluation episode {key[:12]}: {found.problem}; running it again")
        path = session.kept_eval_path(0, index)
        if found.entry is not None:
            write_bytes_atomic(path, found.entry.data)
            try:
                load_episode(path)
                continue
            except EpisodeFileError as exc:
                progress.message(f"ignored the cached evaluation episode {key[:12]}: {exc.problem}; running it again")
        missing.append(index)
    if not missing:
        return True
    spec = session.spec
    report = evaluate(
        spec.task, session.checkpoint_path(0), spec.eval_episodes, seed=spec.seed, workers=1,
        exclude_seeds=policy.training_seeds, keep=len(outcomes), keep_every=KEPT_EVAL_EVERY, only=missing,
    )
    for index, outcome in zip(missing, report.outcomes):
        if outcome.__dict__ != outcomes[index]:
            progress.message(
                f"round 0: evaluation episode {index} run again ended otherwise than the cached evaluation says; "
                "evaluating again"
            )
            return False
    _save_kept(session, 0, report.kept, determinants)
    progress.message(f"round 0: ran {len(missing)} kept evaluation episode(s) again (not in the cache)")
    return True
