"""Registry of the benchmark's controllers: a name -> ``"module:Class"`` table, the
observation mode each one runs in for the benchmark, and :func:`make`.

Classes are imported lazily (only when a controller is built), so the registry can be
imported -- and the benchmark's command line parsed -- without importing
``python-control`` or any other heavy dependency of one controller.  A registered
controller whose module or class is missing fails with :class:`ControllerImportError`
naming it; nothing is skipped silently.

>>> from agents.controllers import registry
>>> registry.names()                                   # doctest: +SKIP
['open_loop', 'fixed_absorber', 'pid', 'soft_torque', 'z_torque', 'lqr', 'lqg']
>>> env = registry.make_env("pid", episode_s=10.0, wd_rpm=90, vd_mm_s=5)  # doctest: +SKIP
>>> ctrl = registry.make("pid", env)                   # doctest: +SKIP

The benchmark builds every run's env with :func:`make_env` (the entry's observation
mode and the controller class's ``action_set``; the scenario as constructor defaults,
so ``from_env`` sees it) and the controller with :func:`make`.

RL policies
-----------
Trained Stable-Baselines3 policies are registered with :func:`register_policy` (one
``agents/policies/NAME.zip`` each, optionally with a sidecar ``NAME.json``; see
:func:`discover_policies`, which the benchmark calls on the policy directory).  They are
``kind="rl"`` entries whose ``target`` is the policy loader class (default
:data:`POLICY_LOADER`, ``agents.rl.sb3:SB3Policy``; only the classes of
:data:`POLICY_LOADERS` are allowed) and whose ``kwargs`` carry ``path=...``; :func:`make`
then calls ``Loader.from_env(env, path=..., obs_mode=...)`` like any controller.

Policies are code (trust model)
-------------------------------
An SB3 ``.zip`` and its ``VecNormalize`` ``.pkl`` are Python pickles: loading one runs
whatever code it carries.  So :func:`discover_policies` registers only the policies
whose files are listed, with their SHA-256, in the manifest committed with them,
``MANIFEST`` in the policy directory (:data:`MANIFEST_NAME`).  Its format is that of
``sha256sum``: one ``<64 hex digits>  <file name>`` line per file (names relative to the
directory, no ``..``), ``#`` comments and blank lines ignored, so
``cd agents/policies && grep -v '^#' MANIFEST | sha256sum -c`` checks it too.  A policy
``NAME`` needs ``NAME.zip``, its statistics file (``NAME.vecnormalize.pkl`` unless the
sidecar says otherwise) and its sidecar ``NAME.json`` (when present) listed with
matching hashes; ``scripts/ship_policy.py`` writes the lines (:func:`update_manifest`).
The verified hashes are pinned in the entry (``sha256``, ``vecnormalize_sha256``) and
checked again on the exact bytes that are unpickled (:func:`agents.rl.sb3.load_model`), so
a file swapped after discovery is refused too.

A sidecar is validated before anything is imported or unpickled
(:func:`read_sidecar`): valid JSON, a ``loader`` from :data:`POLICY_LOADERS` (the one
whitelist of every entry point), ``kwargs`` keys from :data:`SIDECAR_KWARGS`, a residual
``base`` that is a registered classical controller, and a ``vecnormalize`` path that
resolves inside the policy's own directory (no ``..`` escape, no absolute path
elsewhere).  A policy that fails any check is refused (:class:`PolicyRefused`, one line
naming the file and why): it is reported and left out (:data:`REFUSED`), the other
policies and controllers are unaffected.  ``allow_untrusted=[PATH, ...]`` (the scripts'
``--allow-untrusted PATH``) is the one way to register a file without the manifest; it
reports what will be unpickled (the files and their SHA-256) first.

The policy directory is :func:`policy_dir`: ``$DRILL_ENV_POLICY_DIR`` if set (tests),
else :data:`POLICY_DIR`.  A ``MANIFEST`` vouches for its files only in a folder whose
location is trusted (:func:`manifest_untrusted`): inside the repository that holds this
code (:data:`REPOSITORY`), or named explicitly -- :func:`trust_policy_dir`, the scripts'
``--trust-policy-dir DIR``, or ``$DRILL_ENV_TRUST_POLICY_DIR`` (folders separated by
``os.pathsep``).  Anywhere else, a planted file plus its line in a planted ``MANIFEST``
would run; so every policy there is refused unless named with ``allow_untrusted``.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

__all__ = ["Entry", "ControllerImportError", "PolicyRefused", "UntrustedPolicyWarning",
           "REGISTRY", "REFUSED", "POLICY_LOADER", "POLICY_LOADERS", "POLICY_DIR",
           "POLICY_DIR_ENV", "MANIFEST_NAME", "REPOSITORY", "TRUST_DIR_ENV", "TRUSTED_DIRS",
           "trust_policy_dir", "manifest_untrusted", "SIDECAR_KWARGS", "PolicyFiles",
           "policy_dir", "sha256_file", "read_manifest", "update_manifest", "read_sidecar",
           "inspect_policy", "register", "register_policy", "discover_policies", "get",
           "names", "load_class", "action_set_of", "make_env", "make", "with_obs"]

#: the class that loads an SB3 ``.zip`` policy as a :class:`~agents.controllers.base.Controller`
#: (to be written by the RL issue; ``from_env(env, path=..., obs_mode=...)``)
POLICY_LOADER = "agents.rl.sb3:SB3Policy"
#: the policy loader classes a sidecar (or :func:`register_policy`) may name: the one
#: whitelist shared by every entry point (the benchmark, ``scripts/evaluate.py``)
POLICY_LOADERS = ("agents.rl.sb3:SB3Policy", "agents.rl.residual:ResidualPolicy")
#: where trained policies live (``NAME.zip`` + ``NAME.vecnormalize.pkl`` + optional
#: ``NAME.json``, and the ``MANIFEST`` of their hashes)
POLICY_DIR = Path(__file__).resolve().parents[1] / "policies"
#: environment variable that points the policy directory elsewhere (tests)
POLICY_DIR_ENV = "DRILL_ENV_POLICY_DIR"
#: the manifest of trusted policy files, in the policy directory
MANIFEST_NAME = "MANIFEST"
#: the checkout (or installation) that holds this code: a policy folder inside it is
#: trusted by location
REPOSITORY = Path(__file__).resolve().parents[2]
#: environment variable naming policy folders outside :data:`REPOSITORY` whose MANIFEST
#: is trusted (``os.pathsep``-separated)
TRUST_DIR_ENV = "DRILL_ENV_TRUST_POLICY_DIR"
#: folders trusted in this process (:func:`trust_policy_dir`)
TRUSTED_DIRS: set[Path] = set()
#: the ``kwargs`` keys a sidecar may pass to its loader
SIDECAR_KWARGS = ("vecnormalize", "deterministic", "algo", "base", "base_kw", "scale")
#: entry kwargs set by discovery only (the files and their verified hashes); neither a
#: sidecar nor ``make(**kw)`` may set or override them
PINNED_KWARGS = ("path", "vecnormalize", "sha256", "vecnormalize_sha256")

OBS_MODES = ("full", "surface", "field")  # "field": the sensing="field" preset
KINDS = ("classical", "rl")
ACTION_SETS = ("full", "absorber", "surface")


class ControllerImportError(ImportError):
    """A registered controller's module or class cannot be imported."""


class PolicyRefused(ValueError):
    """A policy file that may not be loaded; the message is one line naming the file and
    why (not listed in the manifest, hash mismatch, bad sidecar, ...)."""


class UntrustedPolicyWarning(UserWarning):
    """:func:`discover_policies` refused a policy, or registered an untrusted one."""


@dataclass(frozen=True)
class Entry:
    """One registered controller.

    Attributes
    ----------
    name : str
        Leaderboard name (also the ``--controllers`` name of the benchmark).
    target : str
        ``"module:Class"`` of the :class:`~agents.controllers.base.Controller` subclass.
    obs : {"full", "surface"}
        Observation mode the controller runs in for the benchmark.
    kind : {"classical", "rl"}
    action_set : str or None
        Env action set; ``None``: the class attribute ``action_set`` (read on import).
    kwargs : dict
        Keyword arguments always passed to ``from_env`` (e.g. a policy's ``path``).
    quick_kwargs : dict
        Extra ``from_env`` keyword arguments for the benchmark's ``--quick`` mode
        (cheaper tuning for CI).
    description : str
        One line for listings.
    oracle : bool
        True for a controller that tunes itself by simulating the scenario it is scored
        on (no rig can): the benchmark shows it in its own group and the RL claims are
        made against the best non-oracle classical controller.
    """

    name: str
    target: str
    obs: str = "full"
    kind: str = "classical"
    action_set: str | None = None
    kwargs: dict = field(default_factory=dict)
    quick_kwargs: dict = field(default_factory=dict)
    description: str = ""
    oracle: bool = False


#: name -> :class:`Entry`, in registration order (the benchmark's default order)
REGISTRY: dict[str, Entry] = {}
#: policy name -> the one-line reason :func:`discover_policies` refused it
REFUSED: dict[str, str] = {}


def _check_entry(e: Entry) -> None:
    if not e.name or not isinstance(e.name, str) or any(c in e.name for c in ", \t\n"):
        raise ValueError(f"controller name must be a non-empty word without commas or "
                         f"spaces, got {e.name!r}")
    mod, sep, cls = e.target.partition(":")
    if not (mod and sep and cls):
        raise ValueError(f"{e.name}: target must be 'module:Class', got {e.target!r}")
    if e.obs not in OBS_MODES:
        raise ValueError(f"{e.name}: obs must be one of {OBS_MODES}, got {e.obs!r}")
    if e.kind not in KINDS:
        raise ValueError(f"{e.name}: kind must be one of {KINDS}, got {e.kind!r}")
    if e.action_set is not None and e.action_set not in ACTION_SETS:
        raise ValueError(f"{e.name}: action_set must be one of {ACTION_SETS} or None, "
                         f"got {e.action_set!r}")


def register(name: str, target: str, obs: str = "full", kind: str = "classical",
             action_set: str | None = None, kwargs: dict | None = None,
             quick_kwargs: dict | None = None, description: str = "",
             overwrite: bool = False, oracle: bool = False) -> Entry:
    """Register a controller class under ``name`` (see :class:`Entry`); returns the entry.

    Re-registering an existing name raises ``ValueError`` unless ``overwrite``.
    """
    e = Entry(name, target, obs, kind, action_set, dict(kwargs or {}),
              dict(quick_kwargs or {}), description, bool(oracle))
    _check_entry(e)
    if name in REGISTRY and not overwrite:
        raise ValueError(f"controller {name!r} is already registered "
                         f"({REGISTRY[name].target}); pass overwrite=True to replace it")
    REGISTRY[name] = e
    return e


def register_policy(name: str, path, obs: str = "full", action_set: str = "full",
                    loader: str = POLICY_LOADER, description: str = "",
                    overwrite: bool = False, **kwargs) -> Entry:
    """Hook for trained RL policies: register the SB3 policy file ``path`` as the
    ``kind="rl"`` controller ``name``.

    This is the programmatic hook: it checks no manifest (the caller vouches for the
    file); :func:`discover_policies` is what verifies files before registering them.

    Parameters
    ----------
    name : str
        Leaderboard name.
    path : str or Path
        The policy ``.zip`` (SB3 ``model.save``); must exist.
    obs, action_set : str
        The observation mode and action set the policy was trained in (the benchmark
        builds its env that way).
    loader : str
        ``"module:Class"`` of the controller that wraps a loaded policy, one of
        :data:`POLICY_LOADERS`; its ``from_env(env, path=..., obs_mode=..., **kwargs)``
        is called by :func:`make`.  Default :data:`POLICY_LOADER`.
    **kwargs
        Further ``from_env`` keyword arguments (e.g. ``deterministic=True``,
        ``vecnormalize=``, the pinned ``sha256=``); ``path`` is always ``path``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"policy {name!r}: no file {path}")
    if loader not in POLICY_LOADERS:
        raise ValueError(f"policy {name!r}: loader {loader!r} is not one of "
                         f"{', '.join(POLICY_LOADERS)}")
    return register(name, loader, obs=obs, kind="rl", action_set=action_set,
                    kwargs={**kwargs, "path": str(path)},
                    description=description or f"RL policy {path.name}", overwrite=overwrite)


# -- the policy trust checks -------------------------------------------------------------
def policy_dir() -> Path:
    """The policy directory: ``$DRILL_ENV_POLICY_DIR`` if set, else :data:`POLICY_DIR`."""
    env = os.environ.get(POLICY_DIR_ENV)
    return Path(env) if env else POLICY_DIR


def trust_policy_dir(directory) -> Path:
    """Trust the ``MANIFEST`` of ``directory`` in this process although it lies outside
    :data:`REPOSITORY` (the scripts' ``--trust-policy-dir DIR``); returns it resolved."""
    d = Path(directory).resolve()
    TRUSTED_DIRS.add(d)
    return d


def manifest_untrusted(directory) -> str | None:
    """Why the ``MANIFEST`` of ``directory`` may not vouch for its files (one line), or
    None: it may if the folder lies inside :data:`REPOSITORY` or is trusted explicitly
    (:func:`trust_policy_dir`, ``$DRILL_ENV_TRUST_POLICY_DIR``)."""
    d = Path(directory).resolve()
    if d.is_relative_to(REPOSITORY):
        return None
    named = {Path(x).resolve() for x in os.environ.get(TRUST_DIR_ENV, "").split(os.pathsep)
             if x}
    if d in TRUSTED_DIRS | named:
        return None
    return (f"the policy directory {directory} is outside the repository {REPOSITORY}, so "
            f"its {MANIFEST_NAME} vouches only for itself (trust the folder with "
            f"--trust-policy-dir {directory} or ${TRUST_DIR_ENV}, or load one file with "
            "--allow-untrusted)")


def sha256_file(path) -> str:
    """The SHA-256 (hex) of the file ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


_MANIFEST_LINE = re.compile(r"^([0-9a-fA-F]{64}) [ *](.+)$")


def _manifest_name(name: str) -> str | None:
    """``name`` as a manifest key (posix, relative, no ``..``), or None if invalid."""
    n = name.strip().replace("\\", "/")
    parts = n.split("/")
    if not n or n.startswith("/") or any(q in ("", ".", "..") for q in parts):
        return None
    return n


def read_manifest(directory=None) -> tuple[dict[str, str], list[str]]:
    """The manifest of ``directory`` (default :func:`policy_dir`): ``({file name:
    sha256}, problems)``; ``problems`` are one-line messages for malformed lines (each
    ignored: its file counts as unlisted).  A missing manifest lists nothing."""
    directory = policy_dir() if directory is None else Path(directory)
    path = directory / MANIFEST_NAME
    out: dict[str, str] = {}
    problems: list[str] = []
    if not path.is_file():
        return out, problems
    for i, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        m = _MANIFEST_LINE.match(line)
        name = _manifest_name(m.group(2)) if m else None
        if name is None:
            problems.append(f"{path}: line {i} is not '<sha256>  <file name>' (ignored)")
            continue
        if name in out and out[name] != m.group(1).lower():
            problems.append(f"{path}: line {i}: {name} listed twice with different hashes "
                            "(ignored)")
            out[name] = ""  # matches no file
            continue
        out[name] = m.group(1).lower()
    return out, problems


def update_manifest(directory, files) -> Path:
    """Record the SHA-256 of ``files`` (paths inside ``directory``) in
    ``directory/MANIFEST``, replacing their old lines and keeping the others; returns
    the manifest's path.  Used by ``scripts/ship_policy.py``."""
    directory = Path(directory)
    root = directory.resolve()
    new = {}
    for f in files:
        f = Path(f)
        rp = f.resolve()
        if not rp.is_relative_to(root):
            raise ValueError(f"{f} is not inside {directory}")
        new[rp.relative_to(root).as_posix()] = sha256_file(rp)
    path = directory / MANIFEST_NAME
    old, _ = read_manifest(directory)
    entries = {k: v for k, v in old.items() if v and k not in new}
    entries.update(new)
    head = ["# SHA-256 of every policy file the benchmark may load (sha256sum format:",
            "# '<hash>  <file name>', names relative to this folder); written by",
            "# scripts/ship_policy.py.  Check: grep -v '^#' MANIFEST | sha256sum -c",
            "# A file not listed here, or whose hash differs, is refused (agents/controllers/registry.py)."]
    path.write_text("\n".join(head + [f"{h}  {n}" for n, h in sorted(entries.items())])
                    + "\n")
    return path


def _default_vecnormalize(zp: Path) -> Path:
    return zp.with_name(zp.stem + ".vecnormalize.pkl")


def read_sidecar(side, root=None) -> dict:
    """The validated sidecar ``side`` (``NAME.json``; ``{}`` if there is none), without
    importing or unpickling anything.

    Raises :class:`PolicyRefused` (naming the file) on invalid JSON or a non-object; a
    ``loader`` outside :data:`POLICY_LOADERS`; ``obs``/``action_set`` not a known mode;
    ``kwargs`` not a mapping or with keys outside :data:`SIDECAR_KWARGS`; a residual
    ``base`` that is not a registered classical controller; a ``vecnormalize`` that is
    not a path (or ``false``) resolving inside ``root`` (default: the sidecar's folder).
    The returned ``kwargs["vecnormalize"]``, when given, is the resolved ``Path`` (or
    ``False``).
    """
    side = Path(side)
    if not side.is_file():
        return {}
    root = (side.parent if root is None else Path(root)).resolve()
    try:
        meta = json.loads(side.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PolicyRefused(f"{side}: malformed sidecar JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise PolicyRefused(f"{side}: the sidecar must be a JSON object, got "
                            f"{type(meta).__name__}")
    loader = meta.get("loader", POLICY_LOADER)
    if loader not in POLICY_LOADERS:
        raise PolicyRefused(f"{side}: loader {loader!r} is not an allowed policy loader "
                            f"({', '.join(POLICY_LOADERS)})")
    if meta.get("obs", "full") not in OBS_MODES:
        raise PolicyRefused(f"{side}: obs must be one of {OBS_MODES}, got {meta['obs']!r}")
    if meta.get("action_set", "full") not in ACTION_SETS:
        raise PolicyRefused(f"{side}: action_set must be one of {ACTION_SETS}, got "
                            f"{meta['action_set']!r}")
    if not isinstance(meta.get("description", ""), str):
        raise PolicyRefused(f"{side}: description must be a string")
    if "algo" in meta and not isinstance(meta["algo"], str):
        raise PolicyRefused(f"{side}: algo must be a string")
    kw = meta.get("kwargs", {})
    if kw is None:
        kw = {}
    if not isinstance(kw, dict):
        raise PolicyRefused(f"{side}: kwargs must be a JSON object")
    bad = sorted(set(kw) - set(SIDECAR_KWARGS))
    if bad:
        raise PolicyRefused(f"{side}: kwargs {', '.join(map(repr, bad))} not allowed "
                            f"(allowed: {', '.join(SIDECAR_KWARGS)})")
    kw = dict(kw)
    if "base" in kw:
        base = kw["base"]
        if not isinstance(base, str) or base not in REGISTRY \
                or REGISTRY[base].kind != "classical":
            raise PolicyRefused(f"{side}: base {base!r} is not a registered classical "
                                "controller")
        if not isinstance(kw.get("base_kw", {}) or {}, dict):
            raise PolicyRefused(f"{side}: base_kw must be a JSON object")
    if "scale" in kw and (isinstance(kw["scale"], bool)
                          or not isinstance(kw["scale"], (int, float))):
        raise PolicyRefused(f"{side}: scale must be a number")
    if "deterministic" in kw and not isinstance(kw["deterministic"], bool):
        raise PolicyRefused(f"{side}: deterministic must be true or false")
    if "algo" in kw and not isinstance(kw["algo"], str):
        raise PolicyRefused(f"{side}: kwargs.algo must be a string")
    if "vecnormalize" in kw:
        v = kw["vecnormalize"]
        if v is False:
            pass
        elif not isinstance(v, str) or not v:
            raise PolicyRefused(f"{side}: vecnormalize must be a file name in {root} or "
                                "false")
        else:
            rp = (side.parent / v).resolve()
            if not rp.is_relative_to(root):
                raise PolicyRefused(f"{side}: vecnormalize {v!r} points outside {root}")
            kw["vecnormalize"] = rp
    meta = dict(meta)
    meta["kwargs"] = kw
    return meta


@dataclass(frozen=True)
class PolicyFiles:
    """A policy's files, checked by :func:`inspect_policy`.

    ``zip``, ``vecnormalize`` (``None``: the policy uses raw observations) and
    ``sidecar`` (``None``: none) are resolved paths; ``hashes`` maps each to its SHA-256
    (verified against the manifest when ``trusted``); ``meta`` is the validated sidecar.
    """

    name: str
    zip: Path
    vecnormalize: Path | None
    sidecar: Path | None
    meta: dict
    hashes: dict
    trusted: bool

    def unpickles(self) -> str:
        """One line: the files loading this policy unpickles, with their SHA-256."""
        files = [self.zip] + ([self.vecnormalize] if self.vecnormalize else [])
        return " and ".join(f"{f} (sha256 {self.hashes[f]})" for f in files)

    def register_kwargs(self) -> dict:
        """The :func:`register_policy` arguments (the files and their hashes pinned)."""
        m = self.meta
        kw = {k: v for k, v in m.get("kwargs", {}).items() if k != "vecnormalize"}
        if "algo" in m and "algo" not in kw:
            kw["algo"] = m["algo"]
        kw.update(vecnormalize=str(self.vecnormalize) if self.vecnormalize else False,
                  sha256=self.hashes[self.zip],
                  vecnormalize_sha256=(self.hashes[self.vecnormalize]
                                       if self.vecnormalize else None))
        return dict(obs=m.get("obs", "full"), action_set=m.get("action_set", "full"),
                    loader=m.get("loader", POLICY_LOADER),
                    description=m.get("description", ""), **kw)


def inspect_policy(zip_path, trusted: bool = True, directory=None,
                   vecnormalize=None) -> PolicyFiles:
    """Check the policy ``zip_path`` without importing or unpickling anything; returns
    its :class:`PolicyFiles` or raises :class:`PolicyRefused` (one line: the file and
    why).

    The sidecar is validated (:func:`read_sidecar`, paths confined to the zip's folder);
    the statistics file is ``vecnormalize`` if given (``False``: none; a caller's explicit
    choice, e.g. ``evaluate.py --vecnormalize``), else the sidecar's, else
    ``NAME.vecnormalize.pkl``, and must exist.  With ``trusted`` (default) every file --
    the zip, the statistics, the sidecar -- must lie inside ``directory`` (default
    :func:`policy_dir`), a folder trusted by location (:func:`manifest_untrusted`),
    and be listed in its ``MANIFEST`` with a matching SHA-256.
    ``trusted=False`` (``--allow-untrusted``) skips the manifest only: the hashes are
    still computed (to report and pin them).
    """
    zp = Path(zip_path)
    if zp.suffix != ".zip" or not zp.is_file():
        raise PolicyRefused(f"{zp}: no policy file (an SB3 model .zip)")
    rzip = zp.resolve()
    side = zp.with_suffix(".json")
    meta = read_sidecar(side, root=rzip.parent) if side.is_file() else {}
    sidecar = side.resolve() if side.is_file() else None
    hashes: dict[Path, str] = {}
    if trusted:
        directory = policy_dir() if directory is None else Path(directory)
        root = directory.resolve()
        manifest = directory / MANIFEST_NAME
        where = manifest_untrusted(directory)
        if where is not None:
            raise PolicyRefused(f"{rzip}: {where}")
        listed, _ = read_manifest(directory)

    def check(f: Path) -> None:
        h = hashes[f] = sha256_file(f)
        if not trusted:
            return
        if not f.is_relative_to(root):
            raise PolicyRefused(f"{f}: outside the policy directory {directory} (only "
                                f"files listed in {manifest} are trusted)")
        key = f.relative_to(root).as_posix()
        if key not in listed:
            raise PolicyRefused(f"{f}: not listed in {manifest}"
                                + ("" if manifest.is_file() else " (no manifest)"))
        if h != listed[key]:
            raise PolicyRefused(f"{f}: SHA-256 {h[:16]}... does not match {manifest} "
                                f"({listed[key][:16] or 'invalid'}...)")

    check(rzip)
    if vecnormalize is None:
        vn = meta.get("kwargs", {}).get("vecnormalize", _default_vecnormalize(rzip))
    else:
        vn = vecnormalize
    vn = None if vn is False else Path(vn).resolve()
    if vn is not None:
        if not vn.is_file():
            raise PolicyRefused(f"{vn}: no VecNormalize statistics file for {zp.name} "
                                "(a sidecar's kwargs.vecnormalize may be false: raw "
                                "observations)")
        check(vn)
    if sidecar is not None:
        check(sidecar)
    return PolicyFiles(zp.stem, rzip, vn, sidecar, meta, hashes, trusted)


def _warn(msg: str) -> None:
    warnings.warn(msg, UntrustedPolicyWarning, stacklevel=3)


def discover_policies(directory=None, allow_untrusted=(), report=None) -> list[Entry]:
    """Register every trusted ``*.zip`` in ``directory`` (default :func:`policy_dir`) as
    an RL policy named after the file stem, unless that name is registered already.

    Each one is checked by :func:`inspect_policy` against ``directory/MANIFEST``; a
    refused one is reported (``report(line)``; default: an
    :class:`UntrustedPolicyWarning`), recorded in :data:`REFUSED` and skipped -- it
    never stops the discovery of the others.  The sidecar ``NAME.json`` may give
    ``obs``, ``action_set``, ``loader`` (one of :data:`POLICY_LOADERS`),
    ``description``, ``algo`` and ``kwargs`` (keys :data:`SIDECAR_KWARGS`); otherwise
    ``obs="full"``, ``action_set="full"``.  A missing directory registers nothing.

    ``allow_untrusted``: policy ``.zip`` paths (in ``directory`` or anywhere) to register
    *without* the manifest check, after reporting what will be unpickled (the files and
    their SHA-256, which are pinned in the entry).  Their sidecars are still validated;
    a problem with one of them raises :class:`PolicyRefused` (the caller asked for it).
    """
    directory = policy_dir() if directory is None else Path(directory)
    report = _warn if report is None else report
    allowed = {Path(p).resolve(): Path(p) for p in allow_untrusted}
    out = []
    zips = sorted(directory.glob("*.zip")) if directory.is_dir() else []
    where = manifest_untrusted(directory) if zips else None
    if where is not None:  # one line for the folder; each policy is still recorded
        refused = [z for z in zips if z.resolve() not in allowed and z.stem not in REGISTRY]
        if refused:
            report(f"refused {len(refused)} policy file(s) (not loaded): {where}")
        for z in refused:
            REFUSED[z.stem] = f"{z.resolve()}: {where}"
        zips = [z for z in zips if z.resolve() in allowed]
    elif zips:
        for problem in read_manifest(directory)[1]:
            report(problem)
    seen = set()
    for zp in zips + [p for r, p in allowed.items()
                      if r not in {z.resolve() for z in zips}]:
        rz = zp.resolve()
        if rz in seen:
            continue
        seen.add(rz)
        untrusted = rz in allowed
        if zp.stem in REGISTRY:
            if untrusted:
                raise PolicyRefused(f"{zp}: a controller named {zp.stem!r} is registered "
                                    "already")
            continue
        try:
            pf = inspect_policy(zp, trusted=not untrusted, directory=directory)
            if untrusted:
                report(f"--allow-untrusted: policy {pf.name!r} will unpickle "
                       f"{pf.unpickles()}")
            e = register_policy(pf.name, pf.zip, **pf.register_kwargs())
        except (PolicyRefused, ValueError, OSError) as exc:
            if untrusted:
                raise PolicyRefused(str(exc)) from None
            REFUSED[zp.stem] = str(exc)
            report(f"refused policy {zp.stem!r} (not loaded): {exc}")
            continue
        REFUSED.pop(zp.stem, None)
        out.append(e)
    return out


def names(kind: str | None = None) -> list[str]:
    """Registered names in registration order (optionally only one ``kind``)."""
    return [n for n, e in REGISTRY.items() if kind is None or e.kind == kind]


def get(name) -> Entry:
    """The :class:`Entry` of ``name`` (an :class:`Entry` is returned unchanged)."""
    if isinstance(name, Entry):
        return name
    try:
        return REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; registered: {', '.join(REGISTRY)}") \
            from None


def load_class(name):
    """Import and return the class of ``name`` (or of an :class:`Entry`).

    Raises :class:`ControllerImportError` naming the controller and its target when
    the module or the class is missing (or the module fails to import).
    """
    e = get(name)
    mod_name, _, cls_name = e.target.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as exc:  # ImportError, or an error raised while importing it
        raise ControllerImportError(
            f"controller {e.name!r} ({e.target}) cannot be imported: "
            f"{type(exc).__name__}: {exc}") from exc
    try:
        return getattr(mod, cls_name)
    except AttributeError:
        raise ControllerImportError(
            f"controller {e.name!r} ({e.target}): module {mod_name!r} has no "
            f"{cls_name!r}") from None


def action_set_of(name) -> str:
    """The env action set ``name`` needs: the entry's, else the class's ``action_set``."""
    e = get(name)
    if e.action_set is not None:
        return e.action_set
    return str(getattr(load_class(e), "action_set", "full"))


def make_env(name, episode_s: float = 60.0, obs: str | None = None,
             env_id: str = "DrillString-v0", **env_kwargs):
    """The ``DrillString-v0`` env ``name`` runs in: its benchmark observation mode (or
    ``obs``; ``"field"`` is the env's ``sensing="field"`` preset), its action set, ``episode_s`` of drilling (``max_episode_steps`` to
    match), and ``env_kwargs`` (e.g. the scenario ``wd_rpm=..``, ``eps_mpa=..`` as
    constructor defaults, so that ``from_env`` reads the scenario).  ``env_id``: another
    configuration of the same env (``DrillString-Rig4DOF-v0``, the rigid-bit rig)."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)
    from drill_env.envs.drill_string import DEFAULT_CONTROL_DT

    e = get(name)
    control_dt = float(env_kwargs.get("control_dt", DEFAULT_CONTROL_DT))
    steps = max(1, int(round(float(episode_s) / control_dt)))
    obs = obs or e.obs
    info = {"sensing": "field"} if obs == "field" else {"obs": obs}
    return gym.make(env_id, action_set=action_set_of(e), episode_s=float(episode_s),
                    max_episode_steps=steps, **info, **env_kwargs)


def make(name, env, quick: bool = False, **kw):
    """Build controller ``name`` for ``env``: ``Class.from_env(env, obs_mode=<the env's
    observation mode>, **entry.kwargs, [**entry.quick_kwargs,] **kw)``.

    Raises :class:`ControllerImportError` if the class cannot be imported and
    ``ValueError`` if the env's observation mode is not one the class supports, or if
    ``kw`` overrides the files or hashes a discovered policy was verified with
    (``path``, ``vecnormalize``, ``sha256``, ``vecnormalize_sha256``).
    """
    e = get(name)
    cls = load_class(e)
    obs_mode = getattr(env.unwrapped, "obs_set", e.obs)
    supported = tuple(getattr(cls, "obs_modes", OBS_MODES))
    if obs_mode not in supported:
        raise ValueError(f"controller {e.name!r} supports obs modes {supported}, the env "
                         f"has obs={obs_mode!r}")
    kwargs = dict(e.kwargs)
    if quick:
        kwargs.update(e.quick_kwargs)
    pinned = [k for k in PINNED_KWARGS if k in kw and e.kind == "rl" and "sha256" in kwargs]
    if pinned:
        raise ValueError(f"controller {e.name!r}: {', '.join(pinned)} of a verified policy "
                         "cannot be overridden")
    kwargs.update(kw)
    kwargs.setdefault("obs_mode", obs_mode)
    return cls.from_env(env, **kwargs)


def with_obs(name, obs: str) -> Entry:
    """A copy of ``name``'s entry running in observation mode ``obs``."""
    e = get(name)
    if obs not in OBS_MODES:
        raise ValueError(f"obs must be one of {OBS_MODES}, got {obs!r}")
    return replace(e, obs=obs)


# -- the classical baselines (issue 4) ---------------------------------------------------
register("open_loop", "agents.controllers.fixed:OpenLoop",
         description="nominal voltages, rigid absorber 100 %/100 %")
register("fixed_absorber", "agents.controllers.fixed:FixedAbsorber",
         # --quick: a 3 x 2 grid (over the quick episode's horizon) instead of 7 x 4
         quick_kwargs={"tune_kw": {"k_pcts": (0.4, 1.0, 100.0), "c_pcts": (50.0, 100.0)}},
         oracle=True,
         description="ORACLE: nominal voltages, absorber tuned by an SI grid search that "
                     "simulates the scored scenario (paper Fig. 8)")
register("pid", "agents.controllers.pid:PIDController",
         description="PI table-speed loop + PI(D) feed/WOB loop, tuned on the linear model")
register("soft_torque", "agents.controllers.softtorque:SoftTorque",
         description="SoftTorque tuned PI (Kyllingstad & Nessjoen 2009)")
register("z_torque", "agents.controllers.softtorque:ZTorque",
         description="Z-Torque impedance matching (Dwars 2015)")
register("lqr", "agents.controllers.lqr:LQRController", obs="full",
         description="LQR on the linearised torsional subsystem (dlqr, integral action)")
register("lqg", "agents.controllers.lqr:LQGController", obs="surface",
         description="the LQR gain + Kalman filter from table speed and surface torque")
register("soft_torque_absorber", "agents.controllers.composite:Composite",
         kwargs={"surface": "soft_torque", "absorber": "fixed_absorber",
                 "closed_loop_grid": ((0.1, 0.2, 0.3, 0.4, 0.6, 1.0, 100.0),
                                      (25.0, 50.0, 100.0))},
         quick_kwargs={"quick": True, "closed_loop_grid": ((0.3, 100.0), (25.0,))},
         oracle=True,
         description="ORACLE: SoftTorque on the table + an absorber grid-searched per scenario "
                     "by simulating that scenario with SoftTorque in the loop")
# the semi-active classics (agents/controllers/semiactive.py): SoftTorque on the table, the absorber
# from downhole-local signals, constants tuned once on the training box (no per-scenario
# search); soft_torque_fixed is their non-oracle reference (the absorber held, tuned alike)
register("soft_torque_fixed", "agents.controllers.semiactive:SoftTorqueSemiActive",
         kwargs={"law": "fixed"},
         description="SoftTorque + absorber held at K 0.2 % / C 100 % (tuned once on the "
                     "training box, no per-scenario search)")
register("soft_torque_skyhook", "agents.controllers.semiactive:SoftTorqueSemiActive",
         kwargs={"law": "skyhook"},
         description="SoftTorque + on-off skyhook damping of the BHA (downhole signals)")
register("soft_torque_groundhook", "agents.controllers.semiactive:SoftTorqueSemiActive",
         kwargs={"law": "groundhook"},
         description="SoftTorque + on-off groundhook damping of the bit (downhole signals)")
register("soft_torque_onoff", "agents.controllers.semiactive:SoftTorqueSemiActive",
         kwargs={"law": "onoff"},
         description="SoftTorque + relative displacement-velocity on-off absorber "
                     "(Rakheja & Sankar; downhole signals)")
register("soft_torque_clipped_optimal", "agents.controllers.semiactive:SoftTorqueSemiActive",
         kwargs={"law": "clipped_optimal"},
         description="SoftTorque + clipped-optimal absorber (LQG active force clipped to "
                     "passivity, Dyke et al. 1996; downhole signals)")
# the linear MPC baselines (agents/controllers/mpc.py; needs the mpc extra: osqp)
register("mpc", "agents.controllers.mpc:MPCController", obs="full",
         description="linear MPC (OSQP) on the torsional model: the table-drive range and "
                     "ramp as constraints, absorber held at K 0.2 % / C 100 %")
register("mpc_lqg", "agents.controllers.mpc:MPCLQGController", obs="surface",
         description="the linear MPC on the LQG's Kalman estimate from table speed and "
                     "surface torque")
