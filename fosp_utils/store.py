"""The result store of the sweep: file format, strict encoding, atomic writes, verification, locks.

Files are laid out as ``<out>/<tag>/chi<chi>_seed<NNN>.json``, where ``<tag>``
is ``<engine>-<method>-<objective>-<hash>`` and ``<hash>`` the first 10 hex
digits of the SHA-256 of the shared configuration
(:attr:`fosp_utils.experiment.Job.tag`), so sweeps with different settings
never overwrite each other. Timings go to ``<out>/sweep.log``, never into
result files, so a file's bytes depend on its job only.

Which stored file is usable: :func:`inspect`, the one rule used by the sweep
(before reusing a file) and by :mod:`fosp_utils.results` (before showing
one). A file is

``cached``
    a regular file that parses as strict JSON, has this schema and version,
    the structure below, a matching ``payload_sha256``, the job's
    configuration, and the current code and package versions;
``stale``
    the same but written by other code or packages (usable for reading,
    recomputed by the sweep; the old file is kept as ``<name>.stale``);
``rejected``
    anything else: unreadable, not a regular file (directory, FIFO, socket,
    device: never opened), larger than :data:`MAX_FILE_BYTES`, a ``NaN`` or
    ``Infinity`` literal, nested too deep, missing keys or wrong types,
    another schema, a bad checksum, another configuration. The sweep moves
    it aside as ``<name>.rejected`` (``.rejected1``, ... if taken) and
    recomputes; nothing is deleted.

Concurrency. Every sweep writing into a folder holds a shared POSIX lock on
byte 0 of ``<folder>/.lock`` for its lifetime, and an exclusive lock on one
byte per job (at an offset hashed from the file name) while it checks,
computes and writes that job (:class:`FolderStore`). A second sweep thus
never computes a job another live sweep is computing: it moves on and comes
back to it once the first has written it. Temp files are named after their
job (``.tmp-<name>.<pid>-<random>``) and removed only by the holder of the
job's lock, or, for leftovers of a killed run, by a sweep that finds the
folder lock free. The locks die with their process, so a killed sweep
leaves nothing to clean by hand. They are advisory and between processes.

Result file format (schema ``fosp_utils.sweep/result``, version 1)
--------------------------------------------------------------------
One UTF-8 JSON object (strict: no ``NaN``/``Infinity`` literals), keys in
this order:

``schema``, ``schema_version``
    ``"fosp_utils.sweep/result"`` and ``1``.
``code``
    ``{"fosp_utils": version, "source_sha256": hex}``; the hash covers the
    package modules that can change a number in a result
    (:data:`RESULT_CODE`: models, scenario, inversion, metrics, stability,
    simulators, GA, jobs and seeds, objectives); not this store, the sweep,
    executors, cluster, CLI or readers, so editing those leaves stored
    results current. Each covered module enters by its syntax tree without
    docstrings (:func:`code_fingerprint`): rewording a comment or docstring
    leaves results current too.
``packages``
    ``{"python", "numpy", "scipy", "deap", "moocore"}`` version strings.
``config``
    The full job: ``chi``, ``seed_index``, ``objective`` (``"evaluate"`` for
    the paper's problem), ``method`` (``"exact"``/``"approx"``), ``plant``
    ``{K, T, n}``, ``model`` ``{K, T, n}`` only when the predictor's model
    differs from the plant (absent: a perfect model), ``scenario``
    ``{t_r, r, t_d, d, t_end, dt}``, ``bounds`` ``{name: [lower, upper]}``
    and ``settings`` (every field of :class:`fosp_utils.moga.GASettings`).
``seed``
    The integer that seeded :mod:`random` and the numpy Generator, derived
    from ``(engine, chi, seed_index)`` by SHA-256 (never from run order).
``variables``, ``objectives``
    ``["kp", "ki", "lam"]`` and the objective's two column names
    (``["itae", "energy"]``: ITAE in s^2, energy in s for unit-free u).
``evaluations``
    Every evaluated design in order: columns ``generation`` (0 = initial
    population) and one per variable and objective.
``final_population``
    Columns of the variables and objectives, plus ``rank`` (1 = best) and
    ``crowding``.
``front``
    The rank-1 part of the final population (what MATLAB's gamultiobj
    returns).
``archive``
    Every non-dominated finite design among all evaluations, sorted by the
    first objective.
``history``
    Per generation: ``generation``, ``n_evaluations``, ``n_unstable``,
    ``front1_size``, ``step_size`` and ``spread`` (the last three for
    gamultiobj only; ``"nan"`` for nsga2).
``payload_sha256``
    SHA-256 of the canonical JSON (:func:`fosp_utils.experiment.canonical`)
    of all other keys.

Tables are objects of equal-length column lists. Floats are written with
Python's shortest round-trip ``repr``; non-finite values, which JSON lacks,
are the strings ``"inf"``, ``"-inf"`` and ``"nan"`` (an unstable design has
``"inf"`` for both objectives). :func:`read_result` restores them.
"""

from __future__ import annotations

import ast
import errno
import fcntl
import hashlib
import json
import math
import os
import platform
import secrets
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fosp_utils.experiment import Job, canonical, objective_entry

__all__ = [
    "SCHEMA",
    "SCHEMA_VERSION",
    "RESULT_CODE",
    "MAX_FILE_BYTES",
    "ResultError",
    "Verdict",
    "FolderStore",
    "code_version",
    "package_versions",
    "encode",
    "result_document",
    "write_result",
    "write_atomic",
    "load_document",
    "read_result",
    "decode_tables",
    "inspect",
    "set_aside",
    "result_paths",
    "is_result_name",
]

SCHEMA = "fosp_utils.sweep/result"
SCHEMA_VERSION = 1
#: The package modules whose source can change a number in a result file.
#: The store, sweep, executors, cluster, CLI, readers, plotting and the
#: book's analysis modules are left out, so that editing them does not make
#: stored results stale (tests/store_test.py checks that every module a job
#: imports is classified).
RESULT_CODE: tuple[str, ...] = (
    "_validate.py", "models.py", "scenario.py", "invlap.py", "metrics.py", "stability.py",
    "simulate.py", "exact.py", "batch.py", "approx.py", "approx_sim.py", "moga.py",
    "pareto.py", "ga_operators.py",
    "experiment.py", "objectives.py", "toy_problems.py",
)
#: A stored file larger than this is rejected unread (the paper's files are
#: about 0.1 MB; a 21-seed file the same).
MAX_FILE_BYTES = 256 * 2**20
_TABLES = ("evaluations", "final_population", "front", "archive", "history")
_KEYS = ("schema", "schema_version", "code", "packages", "config", "seed", "variables",
         "objectives", *_TABLES, "payload_sha256")
_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


class ResultError(ValueError):
    """A result file is unreadable, invalid, foreign, or fails its checksum."""


# ---------------------------------------------------------------------------
# Versions


def code_version() -> dict[str, str]:
    """``fosp_utils`` version and SHA-256 of the :data:`RESULT_CODE` modules' code.

    Each module is hashed by its syntax tree with docstrings removed
    (:func:`code_fingerprint`), so an edit to comments, docstrings or layout
    leaves stored results current, while any edit to what the code does marks
    them stale.
    """
    import fosp_utils

    pkg = Path(fosp_utils.__file__).parent
    h = hashlib.sha256()
    for name in RESULT_CODE:
        h.update(name.encode() + b"\0" + _fingerprint_of(pkg / name).encode() + b"\0")
    return {"fosp_utils": str(fosp_utils.__version__), "source_sha256": h.hexdigest()}


def code_fingerprint(source: str) -> str:
    """SHA-256 of a module's syntax tree without docstrings, comments or layout.

    ``ast.dump`` without line and column attributes is the same for two
    sources that differ only in comments, blank lines, line breaks or
    docstrings (the leading string constant of a module, class or function).
    """
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()


# Fingerprints by (path, mtime, size): a module is parsed again only when it
# changed, so a sweep that re-hashes before each write stays cheap.
_FINGERPRINTS: dict[tuple[str, int, int], str] = {}


def _fingerprint_of(path: Path) -> str:
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _FINGERPRINTS:
        _FINGERPRINTS[key] = code_fingerprint(path.read_text(encoding="utf-8"))
    return _FINGERPRINTS[key]


def known_fingerprints() -> dict[tuple[str, int, int], str]:
    """A copy of this process's module fingerprints, keyed by ``(path, mtime_ns, size)``.

    For :func:`seed_fingerprints` in a worker process: the key is checked
    against the file before a fingerprint is used, so a module edited since
    is parsed again.
    """
    return dict(_FINGERPRINTS)


def seed_fingerprints(fingerprints: dict[tuple[str, int, int], str]) -> None:
    """Add fingerprints computed by another process (:func:`known_fingerprints`)."""
    _FINGERPRINTS.update(fingerprints)


def package_versions() -> dict[str, str]:
    """Versions of Python and of the numerical packages a result depends on."""
    import deap
    import moocore
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "deap": str(deap.__version__),
        "moocore": str(moocore.__version__),
    }


# ---------------------------------------------------------------------------
# Encoding


def encode(x: object) -> object:
    """Plain JSON types of ``x``; non-finite floats become ``"inf"``, ``"-inf"``, ``"nan"``."""
    if isinstance(x, dict):
        return {str(k): encode(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [encode(v) for v in x]
    if isinstance(x, np.ndarray):
        return [encode(v) for v in x.tolist()]
    if isinstance(x, bool | np.bool_):
        return bool(x)
    if isinstance(x, int | np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        if math.isfinite(v):
            return v
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return x


def _decode_column(values: list[object]) -> NDArray:
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values) and values:
        return np.asarray(values, dtype=np.int64)
    return np.asarray([_NONFINITE[v] if isinstance(v, str) else v for v in values], dtype=float)


def _dumps(obj: object, depth: int = 0) -> str:
    # Objects one key per line; lists of scalars on one line: readable and
    # about half the size of json's indent mode for long columns.
    pad = "  " * (depth + 1)
    if isinstance(obj, dict) and obj:
        items = [f"{pad}{json.dumps(k)}: {_dumps(v, depth + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * depth + "}"
    return json.dumps(obj, separators=(", ", ": "), allow_nan=False)


def _table(X: NDArray, F: NDArray, names: Sequence[str], objectives: Sequence[str],
           **extra: NDArray) -> dict[str, object]:
    cols: dict[str, object] = dict(extra)
    for j, n in enumerate(names):
        cols[n] = X[:, j]
    for j, n in enumerate(objectives):
        cols[n] = F[:, j]
    return cols


def result_document(job: Job, res: object) -> dict[str, object]:
    """The JSON-ready result document of a finished job (see the module docstring).

    ``res`` is the :class:`fosp_utils.moga.MOGAResult` of the job's run.
    """
    names = job.space.names
    objs = objective_entry(job.objective).columns
    hist = res.history  # type: ignore[attr-defined]
    r = res
    doc: dict[str, object] = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "code": code_version(),
        "packages": package_versions(),
        "config": job.config(),
        "seed": job.seed,
        "variables": list(names),
        "objectives": list(objs),
        "evaluations": _table(r.X_eval, r.F_eval, names, objs,  # type: ignore[attr-defined]
                              generation=r.gen_eval),  # type: ignore[attr-defined]
        "final_population": {
            **_table(r.X, r.F, names, objs),  # type: ignore[attr-defined]
            "rank": r.rank, "crowding": r.crowding,  # type: ignore[attr-defined]
        },
        "front": _table(r.front_X, r.front_F, names, objs),  # type: ignore[attr-defined]
        "archive": _table(r.archive_X, r.archive_F, names, objs),  # type: ignore[attr-defined]
        "history": {f: [getattr(h, f) for h in hist] for f in hist[0]._fields} if hist else {},
    }
    doc = encode(doc)  # type: ignore[assignment]
    doc["payload_sha256"] = hashlib.sha256(canonical(doc).encode()).hexdigest()
    return doc


# ---------------------------------------------------------------------------
# Writing


def _fsync_dir(directory: Path) -> None:
    try:  # make a rename durable; not possible on every platform
        dfd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".tmp-{path.name}.{os.getpid()}-{secrets.token_hex(4)}")


def write_result(path: str | os.PathLike[str], doc: dict[str, object]) -> None:
    """Write ``doc`` atomically (:func:`write_atomic`) as strict JSON.

    A non-finite float raises ``ValueError`` before anything is written.
    """
    write_atomic(path, (_dumps(doc) + "\n").encode("utf-8"))


def write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temp file beside it, fsync, ``os.replace``.

    A reader sees the old file or the new one, never a part; the temp file
    carries its writer's process id, so a live sweep never removes it. The
    file's mode is ``0o666`` less the umask, like any file a program creates.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(path)
    # os.open applies the umask (tempfile.mkstemp would force 0600).
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


# ---------------------------------------------------------------------------
# Reading and verifying


def _reject_constant(name: str) -> object:
    raise ValueError(f"non-standard JSON literal {name}")


def _read_regular(path: Path) -> bytes:
    # Never open what is not a regular file (a FIFO would block forever):
    # lstat first, then open non-blocking and check the opened file again
    # in case it was swapped in between.
    try:
        st = os.stat(path)
    except OSError as e:
        raise ResultError(f"{path}: not readable ({e.strerror or e})") from e
    if not stat.S_ISREG(st.st_mode):
        raise ResultError(f"{path}: not a regular file")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise ResultError(f"{path}: not readable ({e.strerror or e})") from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ResultError(f"{path}: not a regular file")
        if st.st_size > MAX_FILE_BYTES:
            raise ResultError(f"{path}: {st.st_size} bytes, more than {MAX_FILE_BYTES}")
        chunks, size = [], 0
        while True:
            b = os.read(fd, 1 << 20)
            if not b:
                break
            size += len(b)
            if size > MAX_FILE_BYTES:
                raise ResultError(f"{path}: more than {MAX_FILE_BYTES} bytes")
            chunks.append(b)
        return b"".join(chunks)
    except OSError as e:
        raise ResultError(f"{path}: not readable ({e.strerror or e})") from e
    finally:
        os.close(fd)


def _is_str_map(x: object) -> bool:
    return isinstance(x, dict) and all(isinstance(v, str) for v in x.values())


def _is_number(v: object) -> bool:
    return (isinstance(v, int | float) and not isinstance(v, bool)) or v in _NONFINITE


def _check_structure(path: Path, doc: dict) -> None:
    missing = [k for k in _KEYS if k not in doc]
    if missing:
        raise ResultError(f"{path}: missing key(s) {missing}")
    if not (_is_str_map(doc["code"]) and set(doc["code"]) == {"fosp_utils", "source_sha256"}):
        raise ResultError(f"{path}: 'code' must map fosp_utils and source_sha256 to strings")
    if not _is_str_map(doc["packages"]):
        raise ResultError(f"{path}: 'packages' must map names to version strings")
    cfg = doc["config"]
    if not (isinstance(cfg, dict) and isinstance(cfg.get("chi"), int | float)
            and not isinstance(cfg.get("chi"), bool)
            and isinstance(cfg.get("seed_index"), int)
            and not isinstance(cfg.get("seed_index"), bool)):
        raise ResultError(f"{path}: 'config' must be an object with a numeric chi and an "
                          "integer seed_index")
    if isinstance(doc["seed"], bool) or not isinstance(doc["seed"], int):
        raise ResultError(f"{path}: 'seed' must be an integer")
    for key in ("variables", "objectives"):
        v = doc[key]
        if not (isinstance(v, list) and all(isinstance(s, str) for s in v)):
            raise ResultError(f"{path}: {key!r} must be a list of strings")
    for key in _TABLES:
        t = doc[key]
        if not isinstance(t, dict):
            raise ResultError(f"{path}: table {key!r} must be an object of columns")
        lengths = set()
        for name, col in t.items():
            if not (isinstance(col, list) and all(_is_number(v) for v in col)):
                raise ResultError(f"{path}: column {key}.{name} must be a list of numbers")
            lengths.add(len(col))
        if len(lengths) > 1:
            raise ResultError(f"{path}: the columns of {key!r} differ in length")


def load_document(path: str | os.PathLike[str]) -> dict[str, object]:
    """Read and verify a result file; tables stay as stored (lists, ``"inf"`` strings).

    Raises
    ------
    ResultError
        For anything but a regular, strict-JSON, well-formed file of this
        schema and version whose checksum matches (see the module notes).
    """
    path = Path(path)
    raw = _read_regular(path)
    try:
        doc = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        msg = "nested too deeply" if isinstance(e, RecursionError) else str(e)
        raise ResultError(f"{path}: not readable JSON ({msg})") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        raise ResultError(f"{path}: not a {SCHEMA} file")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise ResultError(
            f"{path}: schema version {doc.get('schema_version')!r}, expected {SCHEMA_VERSION}"
        )
    _check_structure(path, doc)
    stored = doc.pop("payload_sha256")
    try:
        digest = hashlib.sha256(canonical(doc).encode()).hexdigest()
    except (ValueError, RecursionError):  # pragma: no cover - excluded by the checks above
        digest = None
    if stored != digest:
        raise ResultError(f"{path}: payload_sha256 does not match the content")
    doc["payload_sha256"] = stored
    return doc


def read_result(path: str | os.PathLike[str]) -> dict[str, object]:
    """Read and verify a result file; tables come back as numpy columns.

    Returns
    -------
    dict
        The document, with ``evaluations``, ``final_population``, ``front``,
        ``archive`` and ``history`` as ``{column: ndarray}`` (``"inf"``
        strings restored to ``inf``).

    Raises
    ------
    ResultError
        As :func:`load_document`.
    """
    return decode_tables(load_document(path))


def decode_tables(doc: dict[str, object]) -> dict[str, object]:
    """A verified document (:func:`load_document`) with its tables as numpy columns."""
    out = dict(doc)
    for key in _TABLES:
        out[key] = {k: _decode_column(v) for k, v in doc[key].items()}  # type: ignore[union-attr]
    return out


@dataclass(frozen=True)
class Verdict:
    """What :func:`inspect` found: ``status`` in ``missing``, ``cached``, ``stale``, ``rejected``.

    ``reason`` says why (empty for ``cached``); ``doc`` is the verified
    document for ``cached`` and ``stale``.
    """

    status: str
    reason: str = ""
    doc: dict | None = None

    @property
    def readable(self) -> bool:
        """A verified file of the job's configuration (``cached`` or ``stale``)."""
        return self.status in ("cached", "stale")


def inspect(job: Job, path: str | os.PathLike[str], code: dict | None = None,
            packages: dict | None = None) -> Verdict:
    """Whether the file at ``path`` is a usable result of ``job``: the one rule.

    ``code`` and ``packages`` default to :func:`code_version` and
    :func:`package_versions`. Never raises for a bad file.
    """
    path = Path(path)
    if not os.path.lexists(path):
        return Verdict("missing", f"{path}: missing")
    try:
        doc = load_document(path)
    except ResultError as e:
        return Verdict("rejected", str(e))
    if doc["config"] != encode(job.config()):
        return Verdict("rejected", f"{path}: configuration differs from the job's")
    code = code_version() if code is None else code
    packages = package_versions() if packages is None else packages
    if doc["code"] != code:
        return Verdict("stale", f"{path}: written by other code ({doc['code']})", doc)
    if doc["packages"] != packages:
        return Verdict("stale", f"{path}: written with other packages ({doc['packages']})", doc)
    return Verdict("cached", "", doc)


def set_aside(path: str | os.PathLike[str], kind: str = "rejected") -> Path:
    """Rename ``path`` (file, folder or special file) to ``<name>.<kind>[N]``; never overwrites."""
    path = Path(path)
    target = path.with_name(f"{path.name}.{kind}")
    k = 1
    while os.path.lexists(target):
        target = path.with_name(f"{path.name}.{kind}{k}")
        k += 1
    os.rename(path, target)
    return target


#: ``chi<float repr>_seed<NNN>.json``: the only names a sweep writes.
def is_result_name(name: str) -> bool:
    """Whether ``name`` is a result file name a sweep writes (``chi0.4_seed000.json``)."""
    import re

    m = re.fullmatch(r"chi([0-9.e+-]+)_seed(\d{3,})\.json", name)
    if not m:
        return False
    try:
        chi = float(m.group(1))
    except ValueError:
        return False
    return repr(chi) == m.group(1) and f"{int(m.group(2)):03d}" == m.group(2)


def result_paths(directory: str | os.PathLike[str]) -> list[Path]:
    """The result-file names in ``directory``, sorted; stray names are left out.

    Raises nothing for a missing or unreadable folder (returns ``[]``).
    """
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    return [Path(directory) / n for n in sorted(names) if is_result_name(n)]


# ---------------------------------------------------------------------------
# Locks


def _lock_offset(name: str) -> int:
    # Byte 0 is the folder lock; a job's byte is hashed from its file name.
    # A collision of two names only serialises those two jobs.
    return 1 + (int.from_bytes(hashlib.sha256(name.encode()).digest()[:7], "big"))


class FolderStore:
    """One sweep's hold on a result folder: the folder lock and per-job claims.

    Opening it creates the folder (moving a file in its place aside), takes
    a shared lock for the sweep's lifetime, and, when no other sweep holds
    the folder, removes the temp files of killed runs. :meth:`close`
    releases everything; so does the process's death.

    Parameters
    ----------
    directory : path
        The ``<out>/<tag>`` folder.
    """

    LOCK_NAME = ".lock"

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self.set_aside: list[tuple[Path, Path]] = []
        if os.path.lexists(self.directory) and not self.directory.is_dir():
            moved = set_aside(self.directory)
            self.set_aside.append((self.directory, moved))
        self.directory.mkdir(parents=True, exist_ok=True)
        lock = self.directory / self.LOCK_NAME
        if os.path.lexists(lock) and not lock.is_file():
            self.set_aside.append((lock, set_aside(lock)))
        self._fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
        self._claims: set[str] = set()
        try:
            fcntl.lockf(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB, 1, 0)
        except OSError as e:
            if e.errno not in (errno.EACCES, errno.EAGAIN):
                raise
            alone = False
        else:
            alone = True
        if alone:
            self._remove_debris(None)
        # Converting the lock is atomic for POSIX locks.
        fcntl.lockf(self._fd, fcntl.LOCK_SH, 1, 0)

    def _remove_debris(self, name: str | None) -> None:
        prefix = ".tmp-" if name is None else f".tmp-{name}."
        try:
            entries = os.listdir(self.directory)
        except OSError:
            return
        for n in entries:
            p = self.directory / n
            if n.startswith(prefix):
                try:
                    if stat.S_ISREG(os.lstat(p).st_mode):
                        p.unlink()
                except OSError:
                    pass

    def claim(self, name: str, *, block: bool = False) -> bool:
        """Take the job ``name``'s lock; ``False`` if another live sweep holds it.

        With ``block=True``, wait until it is free. Leftover temp files of
        the job are removed once it is held.
        """
        flags = fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB)
        try:
            fcntl.lockf(self._fd, flags, 1, _lock_offset(name))
        except OSError as e:
            if e.errno in (errno.EACCES, errno.EAGAIN):
                return False
            raise
        self._claims.add(name)
        self._remove_debris(name)
        return True

    def release(self, name: str) -> None:
        """Release the job ``name``'s lock (no-op if not held)."""
        if name in self._claims:
            fcntl.lockf(self._fd, fcntl.LOCK_UN, 1, _lock_offset(name))
            self._claims.discard(name)

    def close(self) -> None:
        """Release every lock of this sweep on the folder."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
            self._claims.clear()

    def __enter__(self) -> FolderStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
