"""The stale stages of a DVC project run as Ray tasks, recorded by DVC as ``dvc repro`` records them.

``dvc repro`` runs a project's stages one after another. :func:`run_stages` runs the same plan, in the same
order of readiness, with every ready stage's command a Ray task, so the independent cells of a sweep run at once,
one per core or one per cluster CPU. The driver (this process) holds the project's DVC lock for the whole run and
does every DVC step itself, exactly as ``Stage.reproduce`` does it:

1. plan: ``dvc.repo.reproduce.plan_repro`` over the active graph (the stages the targets need, upstream first);
2. a stage whose upstream stages are all done is checked with ``Stage.changed`` (with ``force``: always stale);
   an unchanged stage is skipped, a stale one has its outs removed (``Stage.remove_outs``), is restored from the
   run cache if DVC has it there, and is otherwise sent to Ray with its commands, working directory and
   environment (the driver's, with ``DVC_ROOT`` and ``DVC_STAGE`` as DVC sets them);
3. a stage whose task succeeded is saved, committed and written to ``dvc.lock`` (``Stage.save``, ``Stage.commit``,
   ``ProjectFile.dump_stages``); the lock entries are written in the plan's order, so ``dvc.lock`` is the one a
   sequential ``dvc repro`` writes (in batches: DVC rewrites the whole file for each write);
4. a failed stage (non-zero exit, or its worker lost more often than ``retries``) has its outs removed and no lock
   entry; the stages downstream of it are skipped, every other stage goes on.

Ray retries a task whose worker or node dies (``max_retries = retries``); each try first deletes the stage's outs,
and the command runs with ``PR_SET_PDEATHSIG`` so that it dies with its worker instead of writing on beside the
retry. A command that exits non-zero is not retried (it would fail again).

What the cluster must share: the repository on a shared file system at the same absolute path on every node, and
the same Python environment (the project's ``.venv`` inside it). Tasks read their deps and write their outs there;
nothing but the exit status and the tail of the output travels back. See docs/cluster.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import subprocess
import time
from pathlib import Path
from typing import Callable, Sequence

__all__ = ["StageResult", "RunReport", "run_stages", "run_command", "connect"]

#: Characters of a command's output kept for the report (the end of it, where the error is).
LOG_TAIL = 4000


@dataclasses.dataclass(frozen=True)
class StageResult:
    """What happened to one stage of the plan.

    status: 'ran' (its command ran and it is recorded), 'restored' (from DVC's run cache), 'unchanged',
    'failed' (no outs, no lock entry) or 'skipped' (downstream of a failed stage).
    """

    stage: str
    status: str
    seconds: float = 0.0
    node: str = ""
    error: str = ""


@dataclasses.dataclass
class RunReport:
    """Every stage of the plan, in plan order, and the wall time of the whole run."""

    results: list[StageResult]
    seconds: float

    @property
    def failed(self) -> list[StageResult]:
        return [r for r in self.results if r.status == "failed"]

    def by_status(self, status: str) -> list[str]:
        return [r.stage for r in self.results if r.status == status]


def connect(address: str | None = None, workers: int | None = None) -> str:
    """Start or join Ray. Returns the address of the cluster.

    address (or the ``RAY_ADDRESS`` environment variable): join that cluster (``"auto"``: the one started on this
    machine by ``ray start``). Neither: a local Ray with ``workers`` CPUs (default: one per core). Ray already
    initialised in this process is reused as it is.
    """
    import ray

    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS") or None
        if address is not None:
            ray.init(address=address, include_dashboard=False, logging_level="warning", log_to_driver=False)
        else:
            ray.init(
                num_cpus=workers or os.cpu_count(),
                include_dashboard=False,
                logging_level="warning",
                log_to_driver=False,
            )
    return ray.get_runtime_context().gcs_address


def _die_with_parent() -> None:  # pragma: no cover - runs in the forked child before exec
    import ctypes
    import signal

    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def run_command(commands: Sequence[str], wdir: str, env: dict, outs: Sequence[str], shell: str) -> dict:
    """Run one stage's commands (the body of its Ray task), as DVC's ``cmd_run`` runs them.

    Each command runs in ``wdir`` with ``env`` under ``shell -c`` (``--noprofile --norc`` for bash, as DVC does),
    one after another until one fails. ``outs``: the absolute paths of the stage's non-persistent outs, deleted
    first, so that a retry after a lost worker starts from nothing. Returns {'returncode', 'log' (the output's
    tail), 'node' ('<host> node <Ray node id> pid <worker pid>'), 'seconds'}; the caller removes the outs of a
    failed stage.
    """
    import socket

    start = time.perf_counter()
    for out in outs:
        path = Path(out)
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
    flags = ["--noprofile", "--norc"] if os.path.basename(shell) == "bash" else []
    log, returncode = "", 0
    for cmd in commands:
        proc = subprocess.run(
            [shell, *flags, "-c", cmd],
            cwd=wdir,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            preexec_fn=_die_with_parent if os.name == "posix" else None,
            close_fds=True,
        )
        log = (log + f"> {cmd}\n" + proc.stdout.decode(errors="replace"))[-LOG_TAIL:]
        returncode = proc.returncode
        if returncode != 0:
            break
    node = "-"
    try:
        import ray

        if ray.is_initialized():
            node = ray.get_runtime_context().get_node_id()[:12]
    except ImportError:  # run as a plain function, without Ray
        pass
    return {
        "returncode": returncode,
        "log": log,
        "node": f"{socket.gethostname()} node {node} pid {os.getpid()}",
        "seconds": time.perf_counter() - start,
    }


def _stage_env(stage) -> dict:
    from dvc.env import DVC_ROOT, DVC_STAGE
    from dvc.utils import fix_env

    env = fix_env(None)
    env.setdefault(DVC_ROOT, stage.repo.root_dir)
    env[DVC_STAGE] = stage.addressing
    return env


def run_stages(
    project: str | os.PathLike,
    targets: Sequence[str] = (),
    *,
    force: bool = False,
    retries: int = 1,
    lock_every: float = 30.0,
    exclude: Sequence[str] = (),
    log: Callable[[str], None] = print,
) -> RunReport:
    """Run the stale stages that ``targets`` need (default: all of the project's dvc.yaml) as Ray tasks.

    project: the DVC project's folder (where its dvc.yaml and .dvc are); targets are read from there, as
    ``cd project && dvc repro targets`` reads them. Ray must be initialised
    (:func:`connect`); each stage's task asks for 1 CPU. force: run every planned stage, as
    ``dvc repro --force``. retries: how often a task is retried after its worker or node died. lock_every:
    seconds between writes of dvc.lock (finished stages are written in one batch; all are written at the end,
    also when the run is interrupted). exclude: stage names left out of the targets (a matrix stage's name stands
    for all its cells: ``baselines_cell``); a stage that a remaining target needs still runs, as its upstream.
    Returns the
    :class:`RunReport`; the caller decides what a failed stage means (the ``uvfa ray-repro`` command exits 1).
    """
    import ray
    from dvc.repo import Repo, lock_repo
    from dvc.repo.reproduce import collect_stages, get_active_graph, plan_repro
    from dvc.stage.cache import RunCacheNotFoundError
    from dvc.stage.run import get_executable

    if not isinstance(retries, int) or isinstance(retries, bool) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    if not isinstance(lock_every, (int, float)) or isinstance(lock_every, bool) or not lock_every >= 0:
        raise ValueError(f"lock_every must be a number of seconds >= 0, got {lock_every!r}")
    if not ray.is_initialized():
        raise RuntimeError("Ray is not initialised: call uvfa.cluster.connect() first")
    shell = get_executable() or "/bin/sh"
    task = ray.remote(num_cpus=1, max_retries=retries)(run_command)
    start = time.perf_counter()
    project = Path(project).resolve()
    repo = Repo(os.fspath(project))
    try:
        with contextlib.chdir(project), lock_repo(repo):  # targets name stages as `cd project && dvc repro` does
            stages = collect_stages(repo, list(targets) or ["dvc.yaml"])
            unknown = sorted(set(exclude) - {s.name.split("@")[0] for s in repo.index.stages})
            if unknown:
                raise ValueError(f"exclude: no stage named {', '.join(unknown)} in {project / 'dvc.yaml'}")
            stages = [s for s in stages if s.name.split("@")[0] not in set(exclude)]
            graph = get_active_graph(repo.index.graph)
            plan = plan_repro(graph, stages)
            planned = set(plan)
            upstream = {s: [u for u in graph.successors(s) if u in planned] for s in plan}
            results: dict = {}
            running: dict = {}  # ObjectRef -> stage
            to_dump: list = []  # stages recorded but not yet written to dvc.lock
            last_dump = time.perf_counter()

            def dump_ready(final: bool = False) -> None:
                # DVC rewrites the whole dvc.lock for each write (a round trip through ruamel.yaml: 10 s for the
                # 22,000 lines of experiments/dvc.lock on a 2-core machine), so entries are written in batches,
                # at most every lock_every seconds and at the end, in plan order (the order dvc repro writes)
                nonlocal last_dump
                if not final and time.perf_counter() - last_dump < lock_every:
                    return
                batch = []
                for s in plan:
                    if s not in results and not final:
                        break
                    if s in to_dump:
                        batch.append(s)
                for path in dict.fromkeys(s.dvcfile.path for s in batch):
                    group = [s for s in batch if s.dvcfile.path == path]
                    group[0].dvcfile.dump_stages(group, update_pipeline=False)
                for s in batch:
                    to_dump.remove(s)
                last_dump = time.perf_counter()

            def finish(s, status: str, **info) -> None:
                results[s] = StageResult(s.addressing, status, **info)
                if status in ("ran", "restored"):
                    to_dump.append(s)
                dump_ready()

            try:
                waiting = list(plan)
                while waiting or running:
                    for s in list(waiting):
                        ups = upstream[s]
                        if any(results.get(u) is None for u in ups):
                            continue
                        waiting.remove(s)
                        if any(results[u].status in ("failed", "skipped") for u in ups):
                            finish(s, "skipped", error="an upstream stage failed")
                            continue
                        if not force and not s.changed(upstream=ups):
                            finish(s, "unchanged")
                            continue
                        if s.frozen or not s.cmd:
                            finish(s, "unchanged")  # dvc repro only verifies these
                            continue
                        s.remove_outs(ignore_remove=False, force=False)
                        if not force:
                            try:
                                repo.stage_cache.restore(s)
                                finish(s, "restored")
                                log(f"{s.addressing}: restored from the run cache")
                                continue
                            except RunCacheNotFoundError:
                                pass
                        s.save_deps()
                        commands = s.cmd if isinstance(s.cmd, list) else s.cmd.splitlines()
                        outs = [os.fspath(o.fs_path) for o in s.outs if not o.persist]
                        running[task.remote(commands, os.fspath(s.wdir), _stage_env(s), outs, shell)] = s
                        log(f"{s.addressing}: submitted")
                    if not running:
                        continue
                    (ref,), _ = ray.wait(list(running), num_returns=1)
                    s = running.pop(ref)
                    try:
                        out = ray.get(ref)
                    except Exception as exc:  # the worker or node died more often than retries allow
                        s.remove_outs(ignore_remove=False, force=False)
                        finish(s, "failed", error=f"{type(exc).__name__}: {exc}"[-LOG_TAIL:])
                        log(f"{s.addressing}: FAILED, its task was lost ({type(exc).__name__})")
                        continue
                    if out["returncode"] != 0:
                        s.remove_outs(ignore_remove=False, force=False)
                        finish(s, "failed", seconds=out["seconds"], node=out["node"], error=out["log"])
                        log(f"{s.addressing}: FAILED (exit {out['returncode']}) on {out['node']}:\n{out['log']}")
                        continue
                    no_cache_outs = any(not o.use_cache for o in s.outs if not (o.is_metric or o.is_plot))
                    s.save(run_cache=not no_cache_outs)
                    s.commit()
                    finish(s, "ran", seconds=out["seconds"], node=out["node"])
                    log(f"{s.addressing}: ran in {out['seconds']:.1f} s on {out['node']}")
            finally:
                for ref in running:  # interrupted: nothing half-written stays, nothing unfinished is recorded
                    ray.cancel(ref, force=True)
                for s in running.values():
                    s.remove_outs(ignore_remove=False, force=False)
                dump_ready(final=True)
    finally:
        repo.close()
    return RunReport([results[s] for s in plan if s in results], time.perf_counter() - start)
