"""The Slurm back end of batch execution: run a command for many indices as one job array — render
its batch script, submit it, follow it, resubmit what was cut short, and submit a job after it.

Each array element runs one index (``SLURM_ARRAY_TASK_ID`` is the index itself): an
:class:`Element` says what it runs, a shell command in which ``{index}`` (or ``{index:05d}``, a
printf integer format) stands for the index; it becomes the exported shell variable ``${index}``
(``${index_05d}``), so it works inside a single-quoted ``bash -c '…'`` too. With ``resume`` and
``results`` the element script decides for itself how to start: if the index's results
directory holds a run that was stopped (``run.json`` status ``interrupted``: ``poroframe run``
exits 3 after a USR1/TERM checkpoint) or killed (status still ``running``) and a checkpoint, it
runs ``resume`` (e.g. ``poroframe run --resume DIR``), otherwise ``command``; and a command that
exits 0 over a run that did not finish (a wrapper) exits 3 instead. The element asks for USR1
``signal_s`` seconds before its wall time (``--signal=B:USR1@…``) and passes it on to the whole
process group of its command, whose exit status it returns once the group has ended.

Following (:func:`wait`): ``squeue --states=all`` for the elements the controller still knows,
``sacct`` for the rest, ``scontrol show job`` where there is no accounting. Each element's
state maps to a verdict (:func:`verdict`): ``active`` (still to come), ``done`` (COMPLETED),
``retry`` (TIMEOUT, CANCELLED, NODE_FAIL, PREEMPTED, BOOT_FAIL, DEADLINE, a FAILED element
whose exit status is not final, e.g. 3 or a signal; one the scheduler no longer knows) or
``failed`` (OUT_OF_MEMORY, a FAILED element with a final exit status: poroframe's 1, a failed
run, and 2, bad input). :func:`run_array` resubmits the ``retry`` indices as a new array, at
most ``retries`` times. Every submission is recorded in ``DIR/slurm/submissions.json``; a new
:func:`run_array` over the same directory first follows the elements of the last one still
queued or running instead of submitting them twice.

Files under ``DIR/slurm/``: ``array-K.sh`` (the K-th submission's batch script),
``after-NAME.sh`` (a job that runs after the arrays), ``logs/index-I.job-J.out`` (each element's
output, one file per attempt). Every Slurm command runs with a timeout; a failure raises
:class:`SlurmError` naming the command and its error output. Times in seconds.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from poroframe.errors import PoroframeError, ScenarioError

COMMAND_TIMEOUT_S = 120.0      # any single sbatch/squeue/sacct/scontrol/scancel call
SUBDIR = "slurm"
RECORD = "submissions.json"

ACTIVE = frozenset({"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "SUSPENDED", "REQUEUED",
                    "REQUEUE_FED", "REQUEUE_HOLD", "RESIZING", "SIGNALING", "STAGE_OUT",
                    "RESV_DEL_HOLD", "STOPPED"})
RETRY = frozenset({"TIMEOUT", "CANCELLED", "NODE_FAIL", "PREEMPTED", "BOOT_FAIL", "DEADLINE",
                   "SPECIAL_EXIT", "UNKNOWN"})
FINAL = frozenset({"OUT_OF_MEMORY", "REVOKED"})
_INDEX_FIELD = re.compile(r"\{index(?::(0?[0-9]*d))?\}")


# the keys of a [scheduler] table (SlurmOptions.from_table) and their types
TABLE_KEYS = {"throttle": int, "ranks": int, "cpus_per_task": int, "time": str, "partition": str, "account": str,
              "sbatch": list, "signal_s": int, "retries": int, "poll_s": (int, float), "job_name": str}


class SlurmError(PoroframeError):
    """A Slurm command that failed or did not answer in time: the command and its error output."""


@dataclass(frozen=True)
class SlurmOptions:
    """How the elements of an array are submitted and retried.

    ``throttle``: at most this many elements at once (``--array=…%N``; 0: no limit);
    ``ntasks``: MPI ranks per element; ``time``: wall time per element in Slurm's format
    (``MM``, ``HH:MM:SS``, ``D-HH:MM``…); ``signal_s``: USR1 this many seconds before the wall
    time (0: none); ``sbatch``: further ``#SBATCH`` options verbatim (``"--mem=4G"``);
    ``retries``: resubmissions of an element cut short; ``poll_s``: seconds between queries;
    ``final_exit_codes``: exit statuses of a FAILED element that a resubmission would repeat."""

    job_name: str = "poroframe"
    throttle: int = 0
    ntasks: int = 1
    cpus_per_task: int = 1
    time: str = "01:00:00"
    partition: str = ""
    account: str = ""
    sbatch: tuple[str, ...] = ()
    signal_s: int = 300
    retries: int = 2
    poll_s: float = 30.0
    final_exit_codes: tuple[int, ...] = (1, 2)

    def __post_init__(self):
        if self.signal_s and self.signal_s >= time_seconds(self.time):
            raise ValueError(f"signal_s = {self.signal_s} s is not shorter than the wall time {self.time}")
        if self.ntasks < 1 or self.cpus_per_task < 1 or self.throttle < 0 or self.retries < 0:
            raise ValueError("ntasks and cpus_per_task must be >= 1, throttle and retries >= 0")

    @classmethod
    def from_table(cls, table: Mapping[str, Any], source: str, where: str = "scheduler") -> "SlurmOptions":
        """From a study's or calibration's ``[scheduler]`` table (``scheduler = "slurm"``; keys
        ``throttle``, ``ranks``, ``cpus_per_task``, ``time``, ``partition``, ``account``,
        ``sbatch``, ``signal_s``, ``retries``, ``poll_s``, ``job_name``); ScenarioError if wrong."""
        kinds = TABLE_KEYS
        values = {}
        for key, value in table.items():
            if key == "scheduler":
                continue
            if key not in kinds:
                raise ScenarioError(source, f"{where}.{key}", f"unknown key; allowed: {', '.join(kinds)}")
            if not isinstance(value, kinds[key]) or isinstance(value, bool):
                raise ScenarioError(source, f"{where}.{key}", f"expected {_kind_name(kinds[key])}, got {value!r}")
            values["ntasks" if key == "ranks" else key] = value
        if not all(isinstance(s, str) for s in values.get("sbatch", [])):
            raise ScenarioError(source, f"{where}.sbatch", "expected a list of sbatch options (\"--mem=4G\")")
        values["sbatch"] = tuple(values.get("sbatch", ()))
        try:
            return cls(**values)
        except ValueError as e:
            raise ScenarioError(source, where, str(e)) from e


def _kind_name(kind) -> str:
    return "a number" if isinstance(kind, tuple) else {int: "an integer", str: "a string", list: "a list"}[kind]


def time_seconds(text: str) -> int:
    """A Slurm time limit (``M``, ``M:S``, ``H:M:S``, ``D-H``, ``D-H:M``, ``D-H:M:S``) in seconds."""
    m = re.fullmatch(r"(?:(\d+)-)?(\d+)(?::(\d+))?(?::(\d+))?", text.strip())
    if not m:
        raise ValueError(f"not a Slurm time limit: {text!r} (MM, HH:MM:SS, D-HH:MM, ...)")
    days, a, b, c = m.groups()
    if days is not None:             # D-H, D-H:M, D-H:M:S
        h, mi, s = int(a), int(b or 0), int(c or 0)
        return ((int(days) * 24 + h) * 60 + mi) * 60 + s
    if c is not None:                # H:M:S
        return (int(a) * 60 + int(b)) * 60 + int(c)
    return int(a) * 60 + int(b or 0)  # M or M:S


@dataclass(frozen=True)
class Element:
    """What the element of index I runs: ``command``, or ``resume`` when ``results`` (a
    directory) holds a stopped or killed run and a checkpoint. Each is a template in which
    ``{index}``/``{index:FMT}`` is I; the commands are shell code (quote paths in them with
    ``shlex.quote``), ``results`` is a path (quoted here). ``python`` reads ``run.json``;
    ``workdir`` is where the commands run (``--chdir``; empty: where sbatch was called)."""

    command: str
    resume: str = ""
    results: str = ""
    python: str = sys.executable
    workdir: str = ""

    def __post_init__(self):
        if bool(self.resume) != bool(self.results):
            raise ValueError("Element: resume and results go together")


@dataclass(frozen=True)
class ElementState:
    """One element as the scheduler last reported it: its job id (``JOB_I``), its state,
    exit status (``exit_code``; ``signal`` if killed by one) and the verdict."""

    index: int
    job: str
    state: str
    exit_code: int = 0
    signal: int = 0
    verdict: str = "active"


def verdict(state: str, exit_code: int, final_exit_codes: Sequence[int] = (1, 2)) -> str:
    """``active``, ``done``, ``retry`` or ``failed`` for a Slurm job state and exit status."""
    if state in ACTIVE:
        return "active"
    if state == "COMPLETED":
        return "done"
    if state == "FAILED":
        return "failed" if exit_code in final_exit_codes else "retry"
    if state in RETRY:
        return "retry"
    return "failed"                  # FINAL, or a state this module does not know


# ---------------------------------------------------------------- the batch script

def array_spec(indices: Sequence[int], throttle: int = 0) -> str:
    """``--array``'s value: the indices as ranges (``0-3,7,9-12``), ``%N`` for a throttle."""
    ordered = sorted(set(int(i) for i in indices))
    if not ordered or ordered[0] < 0:
        raise ValueError(f"array indices must be >= 0 and not empty: {indices!r}")
    parts, start = [], ordered[0]
    for prev, cur in zip(ordered, ordered[1:] + [None]):
        if cur != prev + 1:
            parts.append(str(start) if start == prev else f"{start}-{prev}")
            start = cur
    return ",".join(parts) + (f"%{throttle}" if throttle else "")


def _bash_template(template: str, literal: Callable[[str], str] = str) -> tuple[str, list[str]]:
    """``template`` with its ``{index…}`` fields as shell variables and ``literal`` applied to
    the text between them; the variables' definitions."""
    defs: dict[str, str] = {}
    parts, pos = [], 0
    for m in _INDEX_FIELD.finditer(template):
        fmt = m.group(1)
        name = f"index_{fmt}" if fmt else "index"
        if fmt:
            defs[name] = f"export {name}=$(printf '%{fmt}' \"$index\")"
        parts += [literal(template[pos:m.start()]), "${" + name + "}"]
        pos = m.end()
    return "".join(parts + [literal(template[pos:])]), list(defs.values())


def _in_double_quotes(text: str) -> str:
    """``text`` as it reads between double quotes in bash (a path, not shell code)."""
    return re.sub(r'([\\"$`])', r"\\\1", text)


def sbatch_lines(options: SlurmOptions, log_dir: Path, array: str = "", name: str = "") -> list[str]:
    """The ``#SBATCH`` lines of a script: resources, wall time, signal, output, then the extras."""
    lines = [f"--job-name={name or options.job_name}"]
    if array:
        lines.append(f"--array={array}")
    lines += [f"--ntasks={options.ntasks}", f"--cpus-per-task={options.cpus_per_task}",
              f"--time={options.time}"]
    lines += [f"--partition={options.partition}"] * bool(options.partition)
    lines += [f"--account={options.account}"] * bool(options.account)
    if array and options.signal_s:
        lines.append(f"--signal=B:USR1@{options.signal_s}")
    lines.append(f"--output={log_dir}/index-%a.job-%A.out" if array else f"--output={log_dir}/{name}-%j.out")
    lines += list(options.sbatch)
    return [f"#SBATCH {line}" for line in lines]


_RUN_AND_FORWARD = """\
# run it in its own process group; USR1 (wall time near) and TERM go to all of it
child=
trap '[ -n "$child" ] && kill -s USR1 -- "-$child" 2>/dev/null' USR1
trap '[ -n "$child" ] && kill -s TERM -- "-$child" 2>/dev/null' TERM
set -m
{launch}
child=$!
set +m
while kill -0 "$child" 2>/dev/null; do wait "$child"; done   # a trapped signal ends a wait early
wait "$child"; rc=$?
waited=0                                                     # the rest of its group (a checkpoint)
while kill -0 -- "-$child" 2>/dev/null && [ $waited -lt {linger} ]; do sleep 1; waited=$((waited + 1)); done
{check}echo "poroframe-slurm: index $index: exit status $rc"
exit $rc
"""

_RESUMABLE = """\
# a run stopped (status interrupted) or killed (still running) with a checkpoint: continue it
unfinished() {{
  {python} - "$1/run.json" 2>/dev/null <<'EOF'
import json, sys
sys.exit(json.load(open(sys.argv[1]))["status"] not in ("interrupted", "running"))
EOF
}}
resumable() {{ compgen -G "$1/checkpoints/step-*" >/dev/null && unfinished "$1"; }}
results="{results}"
if resumable "$results"; then mode=resume; else mode=start; fi
"""


_UNFINISHED = """\
if [ $rc -eq 0 ] && unfinished "$results"; then      # a wrapper that exited 0 over a stopped run
  echo "poroframe-slurm: $results did not finish (run.json): exit status 3"; rc=3
fi
"""


def render_script(element: Element, options: SlurmOptions, indices: Sequence[int], log_dir: Path) -> str:
    """The batch script of a job array over ``indices``: each element runs ``element`` for its index."""
    for path in (element.workdir, str(log_dir)):
        if re.search(r"\s", path):
            raise ValueError(f"{path!r}: sbatch options take no paths with white space")
    command, defs = _bash_template(element.command)
    lines = ["#!/bin/bash", *sbatch_lines(options, Path(log_dir), array_spec(indices, options.throttle))]
    if element.workdir:
        lines.insert(2, f"#SBATCH --chdir={element.workdir}")
    lines += ["# generated by poroframe.studies.slurm: element I of the array runs index I",
              "set -u", "export index=$SLURM_ARRAY_TASK_ID"]
    if element.resume:
        resume, more = _bash_template(element.resume)
        results, more2 = _bash_template(element.results, _in_double_quotes)
        lines += sorted(set(defs + more + more2))
        lines.append(_RESUMABLE.format(python=shlex.quote(element.python), results=results).rstrip())
        launch = f'if [ "$mode" = resume ]; then\n  {resume} &\nelse\n  {command} &\nfi'
    else:
        lines += defs + ["mode=start"]
        launch = f"{command} &"
    lines.append('echo "poroframe-slurm: index $index ($mode), job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}'
                 ', restart ${SLURM_RESTART_COUNT:-0}, on $(hostname)"')
    check = _UNFINISHED if element.resume else ""
    lines.append(_RUN_AND_FORWARD.format(launch=launch, linger=max(60, options.signal_s), check=check).rstrip())
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- Slurm commands

def call(args: Sequence[str], timeout: float = COMMAND_TIMEOUT_S, check: bool = True) -> subprocess.CompletedProcess:
    """Run a Slurm command; SlurmError naming it and its error output if it fails or hangs."""
    shown = " ".join(shlex.quote(a) for a in args)
    try:
        done = subprocess.run(list(args), capture_output=True, text=True, timeout=timeout)
    except FileNotFoundError as e:
        raise SlurmError(f"{shown}: {args[0]} not found (is this a Slurm login node?)") from e
    except subprocess.TimeoutExpired as e:
        raise SlurmError(f"{shown}: no answer in {timeout:.0f} s") from e
    if check and done.returncode != 0:
        raise SlurmError(f"{shown}: exit status {done.returncode}: {(done.stderr or done.stdout).strip()}")
    return done


def sbatch(script: Path, *args: str) -> str:
    """Submit ``script`` (``sbatch --parsable``); the job id."""
    out = call(["sbatch", "--parsable", *args, str(script)]).stdout.strip()
    job = out.split(";")[0]
    if not job.isdigit():
        raise SlurmError(f"sbatch --parsable {script}: unexpected answer {out!r}")
    return job


def submit_array(script_dir: Path, element: Element, indices: Sequence[int], options: SlurmOptions) -> str:
    """Write ``DIR/slurm/array-K.sh`` for ``indices``, submit it and record it; the job id."""
    base = Path(script_dir).resolve() / SUBDIR
    (base / "logs").mkdir(parents=True, exist_ok=True)
    records = _records(base)
    script = base / f"array-{len(records)}.sh"
    script.write_text(render_script(element, options, indices, base / "logs"))
    job = sbatch(script)
    records.append(dict(job=job, indices=sorted(set(int(i) for i in indices)), script=script.name,
                        submitted=datetime.now(timezone.utc).isoformat(timespec="seconds")))
    _write_records(base, records)
    return job


def submit_after(script_dir: Path, command: str, after: Sequence[str], options: SlurmOptions,
                 name: str = "analysis") -> str:
    """Submit ``command`` (a shell command) as one job that starts once the jobs ``after`` have
    all ended, however they ended (``--dependency=afterany:…``); the job id."""
    base = Path(script_dir).resolve() / SUBDIR
    (base / "logs").mkdir(parents=True, exist_ok=True)
    single = SlurmOptions(job_name=f"{options.job_name}-{name}", time=options.time, partition=options.partition,
                          account=options.account, sbatch=options.sbatch, signal_s=0)
    script = base / f"after-{name}.sh"
    script.write_text("\n".join(["#!/bin/bash", *sbatch_lines(single, base / "logs", name=name),
                                 "set -u", command]) + "\n")
    return sbatch(script, f"--dependency=afterany:{':'.join(after)}", "--kill-on-invalid-dep=yes")


def cancel(jobs: Sequence[str], signal: str = "") -> None:
    """``scancel`` the jobs (or single elements, ``JOB_I``); with ``signal`` (``"USR1"``), send
    that to their batch scripts instead, as Slurm does before the wall time."""
    if jobs:
        call(["scancel", *([f"--signal={signal}", "--batch"] if signal else []), *jobs])


def _records(base: Path) -> list[dict]:
    try:
        return json.loads((base / RECORD).read_text())
    except (OSError, ValueError):
        return []


def _write_records(base: Path, records: list[dict]) -> None:
    tmp = base / f".{RECORD}.tmp"
    tmp.write_text(json.dumps(records, indent=1) + "\n")
    tmp.replace(base / RECORD)


# ---------------------------------------------------------------- states

def _exit(text: str) -> tuple[int, int]:
    code, _, sig = text.strip().partition(":")
    try:
        return int(code), int(sig or 0)
    except ValueError:
        return 0, 0


def _state(index: int, job: str, state: str, exit_text: str, final: Sequence[int]) -> ElementState:
    state = state.split()[0].rstrip("+") if state.strip() else "UNKNOWN"   # "CANCELLED by 0"
    code, sig = _exit(exit_text)
    return ElementState(index, f"{job}_{index}", state, code, sig, verdict(state, code, final))


def _from_squeue(jobs: Sequence[str], final: Sequence[int]) -> dict[tuple[str, int], ElementState]:
    done = call(["squeue", "--noheader", "--array", "--states=all", f"--jobs={','.join(jobs)}",
                 "--Format=ArrayJobID:|,ArrayTaskID:|,State:|,exit_code:"], check=False)
    if done.returncode != 0:
        if "Invalid job id" in done.stderr:
            return {}            # every one of them ended too long ago: the others will say
        raise SlurmError(f"squeue --jobs={','.join(jobs)}: exit status {done.returncode}: "
                         f"{(done.stderr or done.stdout).strip()}")
    found = {}
    for line in done.stdout.splitlines():
        parts = [p.strip() for p in line.split("|")]
        if len(parts) >= 4 and parts[1].isdigit():
            found[(parts[0], int(parts[1]))] = _state(int(parts[1]), parts[0], parts[2], parts[3], final)
    return found


def _from_sacct(job: str, final: Sequence[int]) -> dict[tuple[str, int], ElementState] | None:
    """Ended elements from accounting; None where there is none (no slurmdbd)."""
    done = call(["sacct", "--noheader", "--parsable2", "--allocations", f"--jobs={job}",
                 "--format=JobID,State,ExitCode"], check=False)
    if done.returncode != 0:
        return None
    found = {}
    for line in done.stdout.splitlines():
        ident, state, code = (line.split("|") + ["", "", ""])[:3]
        array, _, index = ident.partition("_")
        if array == job and index.isdigit():
            found[(job, int(index))] = _state(int(index), job, state, code, final)
    return found


def _from_scontrol(job: str, final: Sequence[int]) -> dict[tuple[str, int], ElementState]:
    done = call(["scontrol", "--oneliner", "show", "job", job], check=False)
    found = {}
    for line in done.stdout.splitlines() if done.returncode == 0 else []:
        fields = dict(item.split("=", 1) for item in line.split() if "=" in item)
        index = fields.get("ArrayTaskId", "")
        if fields.get("ArrayJobId") == job and index.isdigit():
            found[(job, int(index))] = _state(int(index), job, fields.get("JobState", ""),
                                              fields.get("ExitCode", "0:0"), final)
    return found


def query(jobs: Mapping[str, Sequence[int]], final_exit_codes: Sequence[int] = (1, 2)) -> dict[int, ElementState]:
    """The state of every index of the arrays ``jobs`` (job id: its indices): squeue, then sacct
    (or scontrol without accounting) for those squeue no longer lists; UNKNOWN (retry) for an
    index no tool knows."""
    found = _from_squeue(list(jobs), final_exit_codes)
    for job, indices in jobs.items():
        if all((job, i) in found for i in indices):
            continue
        ended = _from_sacct(job, final_exit_codes)
        found.update(_from_scontrol(job, final_exit_codes) if ended is None else ended)
    states = {}
    for job, indices in jobs.items():
        for i in indices:
            states[i] = found.get((job, i)) or ElementState(i, f"{job}_{i}", "UNKNOWN", verdict="retry")
    return states


def wait(jobs: Mapping[str, Sequence[int]], poll_s: float = 30.0, timeout_s: float | None = None,
         final_exit_codes: Sequence[int] = (1, 2),
         on_poll: Callable[[dict[int, ElementState]], None] | None = None) -> dict[int, ElementState]:
    """Query every ``poll_s`` seconds until no index of ``jobs`` is active; their last states.
    SlurmError after ``timeout_s`` (the jobs keep running)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    failures = 0
    while True:
        try:
            states = query(jobs, final_exit_codes)
            failures = 0
        except SlurmError:
            failures += 1           # a busy controller: try again at the next poll, a few times
            if failures > 3:
                raise
            states = None
        if states is not None:
            if on_poll is not None:
                on_poll(states)
            if not any(s.verdict == "active" for s in states.values()):
                return states
        if deadline is not None and time.monotonic() > deadline:
            raise SlurmError(f"jobs {', '.join(jobs)}: still running after {timeout_s:.0f} s")
        time.sleep(poll_s)


# ---------------------------------------------------------------- submit, follow, resubmit

def _adopt(base: Path, indices: set[int], final: Sequence[int]) -> dict[str, list[int]]:
    """The indices of the last recorded submission that are still queued or running."""
    records = _records(base)
    if not records:
        return {}
    last = records[-1]
    mine = [i for i in last["indices"] if i in indices]
    if not mine:
        return {}
    try:
        states = query({last["job"]: mine}, final)
    except SlurmError:
        return {}
    active = [i for i, s in states.items() if s.verdict == "active"]
    return {last["job"]: active} if active else {}


def run_array(script_dir: Path, element: Element, indices: Sequence[int], options: SlurmOptions, *,
              timeout_s: float | None = None, log: Callable[[str], None] | None = None,
              on_poll: Callable[[dict[int, ElementState]], None] | None = None) -> dict[int, ElementState]:
    """Run ``element`` for every index as a job array, follow it, resubmit the indices cut short
    (verdict ``retry``) up to ``options.retries`` times; the final state of every index."""
    log = log or (lambda message: None)
    base = Path(script_dir).resolve() / SUBDIR
    todo = sorted(set(int(i) for i in indices))
    final: dict[int, ElementState] = {}
    jobs = _adopt(base, set(todo), options.final_exit_codes)
    for job, adopted in jobs.items():
        log(f"following job {job} (indices {array_spec(adopted)}), submitted earlier")
    attempt = 0
    while True:
        rest = [i for i in todo if not any(i in a for a in jobs.values())]
        if rest:
            job = submit_array(script_dir, element, rest, options)
            log(f"submitted job {job}: indices {array_spec(rest, options.throttle)}")
            jobs[job] = rest
        states = wait(jobs, options.poll_s, timeout_s, options.final_exit_codes, on_poll)
        final.update(states)
        todo = sorted(i for i, s in states.items() if s.verdict == "retry")
        if not todo or attempt >= options.retries:
            break
        attempt += 1
        log(f"resubmitting {len(todo)} element(s) ({attempt}/{options.retries}): "
            + ", ".join(f"{s.job} {s.state}" for i, s in sorted(states.items()) if i in todo))
        jobs = {}
    return final
