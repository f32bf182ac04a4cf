"""The engine process: one teaching session, streamed to one terminal app
(docs/architecture.md, Processes).

    python -m aia_engine.server --socket PATH --task TASK --method METHOD [options]
    python -m aia_engine.server --socket PATH --resume SESSION
    python -m aia_engine.server --catalog

The app makes a private directory (mode 0700) and names a socket path inside it; the engine
listens there (socket mode 0600), takes exactly one client, says ``hello``, then runs the session:
status and control-timeline events go out in order, the wrist and scene views latest-wins.
Commands steer the keyboard teacher, pause, slow down or stop the session. A status goes out
at each phase and after each of its units (demonstration, epoch, evaluation episode, step). With the keyboard
teacher (and with ``--pace``) the engine paces itself at the control rate divided by the speed
factor; a scripted teacher otherwise runs flat out. A stop is safe at any step boundary: the
journal keeps everything saved, and a resume carries on from there.

Its parts: ``transport`` (the private socket and its one client), ``driver`` (the session,
run in this process's main thread, its progress sent as protocol messages, commands read in a
thread), ``operator`` (the keyboard teacher fed from the app's commands), ``episode_view`` (the
live figures of the episode in flight), ``catalog`` (what a new session can be made of) and
``cli`` (the process's arguments). The messages are the typed ones of ``aia_engine.protocol``.

Messages out (fields besides ``type``):

    hello          protocol, session, task, stage_names, max_steps, method, teacher, rounds,
                   episodes_per_round, interactive, paced, control_hz, speed, deadman_s,
                   move_step_m, yaw_step_rad, scene_camera
    status         phase (starting/demos/training/evaluating/teaching), round, total (of the
                   phase), done (units of the phase done: demonstrations, epochs, evaluation
                   or teaching episodes), fraction (done/total), eta_s (seconds left at the
                   rate so far, null until it can be told; always null while teaching),
                   elapsed_s, paused, speed; during an episode also episode, step, source, feedback,
                   control (agent/operator), interventions, stages, success, applied_move (the
                   seq of the move this step applied, else null), episode_counts, counts
                   (n_pos, n_neg, n_cor, f_cor: the session's so far), alpha
    step           round, episode, step, source (agent/teacher), feedback (good/bad/correction/idle)
    episode_done   round, episode, summary (seed, success, length, stages, interventions, counts)
    train_progress round, epoch, epochs, loss, val_loss, and done, total, fraction, eta_s, elapsed_s
    eval_progress  round, done, total, and fraction, eta_s, elapsed_s
    round_done     round, record (aia_engine.teach.report.round_record)
    log            level (info/warning/error), text; a warning answers a command the engine
                   cannot use (a good or bad mark while the operator is in control: marks
                   label the robot's steps), an error a malformed one (see aia_engine.protocol)
    error          message (the session failed; the engine exits with status 1)
    finished       session, complete (false when stopped early), reason
    catalog        tasks, methods, profiles, settings, protocol (printed, for ``--catalog``)

Commands in: take_over, release, move (dpos [x, y, z], dyaw, gripper, seq), good, bad, abort,
pause (on), speed (factor, 0.05 to 1), quit. A command the engine cannot use gets a warning
``log``, a malformed frame an error ``log`` that names the problem; either way the session goes
on and the next frame is read. Bytes that cannot be frames at all get an error ``log`` and stop
the session, as a lost connection does: at the next safe point, everything saved kept.

Exit status: 0 finished or stopped (quit, the app went away), 1 the session failed (the app got
an ``error``), 2 bad usage.
"""

