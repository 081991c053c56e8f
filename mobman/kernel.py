"""The compiled integration kernel, bound to a platform.

:func:`rk4_for` returns the RK4 kernel of ``mobman/kernel_template.py``
specialised to one platform's ``fields`` function: one compiled kernel per
model (its sizes n and m are compile-time constants; the number of basis
functions is read from the arguments). numba caches compiled code per
source file, so for a platform whose ``fields`` is a top-level function of
an importable module the kernel source is written, with an import of that
function, to a file of its own under the cache directory
(``$MOBMAN_CACHE_DIR`` or ``~/.cache/mobman``) and compiled with
``cache=True``: later processes load it in well under a second. Any other
``fields`` (a lambda, a function in a notebook) gets a kernel compiled in
memory for the life of the process.

The file name carries a key (:func:`kernel_key`) over everything that is
compiled into the kernel: the generated source (template and header), the
source of every module whose functions ``fields`` reaches, the values of
the module globals they read (numba freezes globals as constants), and the
versions of mobman, numba, NumPy and Python. A function is reached as
numba resolves it: a global of the function (``from helpers import
scale``) or an attribute read from a module global (``helpers.scale()``,
``pkg.sub.scale()``, found in the bytecode as a global load followed by
attribute loads), recursively. Modules of NumPy, numba and the standard
library are not entered (their versions are in the key, and numba compiles
its own implementations of their functions). Editing a helper or a global
of a user model therefore gives a new kernel in the next process.

Caches heal themselves: a generated file whose text is not the expected
one is rewritten (with a warning), and any failure to import or load a cached kernel (a
truncated ``.py``, ``.nbi`` or ``.nbc``, an unusable cache folder) is a
cache miss: a one-line :class:`mobman.errors.CacheWarning`, the cached
files are removed and the kernel is rebuilt; if that fails too, it is
compiled in memory.

A read-only cache folder (a shared, pre-filled ``MOBMAN_CACHE_DIR``) is
used as it is when it holds the kernel: numba's own locators accept only
folders they can write, so a locator of this module lets numba load from
it, and a kernel that cannot be saved there stays in memory with a
warning. A read-only folder without the kernel is a warning and an
in-memory compilation; nothing is written elsewhere.

:func:`guarded_cache` gives the same protection to the package's own
compiled functions (``cache=True`` in :mod:`mobman.frozen`): an unreadable
``.nbi`` or ``.nbc`` in the package's ``__pycache__`` is a miss (a warning,
the files removed, a recompilation), not an exception.
"""

import contextlib
import dis
import functools
import hashlib
import importlib.util
import os
import sys
import types
import warnings
from pathlib import Path

from .errors import CacheWarning
from .errors import one_line as _one_line
from .io import check_writable, write_bytes

__all__ = ["rk4_for", "cache_dir", "kernel_key", "guarded_cache",
           "sparsity", "SPECIALISE_NB", "SPARSITY_SAMPLES"]

_TEMPLATE = Path(__file__).with_name("kernel_template.py")
_MARKER = "# MOBMAN-KERNEL-START"
_KERNELS = {}  # (fields dispatcher, n, m, nb or 0) -> kernel module
_READ_ONLY = set()  # kernel folders numba may load from without writing
#: Types of global values hashed by value (anything else: by type name).
_VALUE_TYPES = (bool, int, float, complex, str, bytes, type(None))


#: Compile one kernel per number of basis functions instead of one per
#: model: ``nb`` becomes a compile-time constant (``NB_`` of the template).
#: Faster kernels, one more compilation per number of harmonics used.
SPECIALISE_NB = True


def _header(n, m, nb, pattern, cache):
    pa, pb = pattern if pattern is not None else _dense(n, m)
    return ("fields = numba.njit(inline='always')"
            "(getattr(_fields, 'py_func', _fields))\n"
            f"N_, M_, NB_ = {n}, {m}, {nb}\nCACHE = {cache}\n"
            f"NA_, PA_ = {len(pa)}, {tuple(pa) or ((0, 0),)}\n"
            f"NB2_, PB_ = {len(pb)}, {tuple(pb) or ((0, 0),)}\n\n")


def _dense(n, m):
    return (tuple((a, b) for a in range(n) for b in range(n)),
            tuple((a, i) for a in range(n) for i in range(m)))


#: Sample points of :func:`sparsity`.
SPARSITY_SAMPLES = 8


def sparsity(platform):
    """The entries of A = d(G u)/dq and B = G that may be nonzero.

    The platform's ``fields`` (its Python function, with numpy's bounds
    checks) at :data:`SPARSITY_SAMPLES` seeded random postures and controls
    (standard normal) with its parameters: an entry is in the pattern if it
    is nonzero (or not finite) at one of them; a sample that raises is
    skipped, and with none left every entry is in. Returns ``(pa, pb)``,
    tuples of (row, column) pairs in row-major order; the header of the
    kernel fixes them (``PA_``, ``PB_``) for the adjoint sweep's tape, which
    reports an entry outside them (``rk4_sparse_tape``'s ``off``).
    """
    import numpy as np
    n, m = platform.n, platform.m
    fn = getattr(platform.fields, "py_func", platform.fields)
    c = np.array(platform.params, dtype=float)
    key = (fn, n, m, c.tobytes())
    found = _SPARSITY.get(key)
    if found is None:
        found = _SPARSITY[key] = _sample_sparsity(fn, n, m, c)
    return found


_SPARSITY = {}


def _sample_sparsity(fn, n, m, c):
    import numpy as np
    rng = np.random.default_rng(18)
    nzA, nzB, seen = np.zeros((n, n), bool), np.zeros((n, m), bool), False
    for _ in range(SPARSITY_SAMPLES):
        q, u = rng.normal(size=n), rng.normal(size=m)
        A, B = np.zeros((n, n)), np.zeros((n, m))
        try:
            with np.errstate(all="ignore"):
                fn(q, u, c.copy(), B, A)
        except Exception:   # noqa: BLE001 (a sample the model refuses)
            continue
        seen = True
        nzA |= ~(A == 0.0)
        nzB |= ~(B == 0.0)
    if not seen:
        return _dense(n, m)
    return (tuple((int(a), int(b)) for a, b in np.argwhere(nzA)),
            tuple((int(a), int(i)) for a, i in np.argwhere(nzB)))


def cache_dir():
    """Directory holding the generated kernel modules."""
    root = os.environ.get("MOBMAN_CACHE_DIR") or Path.home() / ".cache" / "mobman"
    return Path(root) / "kernels"


def _importable(fn):
    module = getattr(fn, "__module__", None)
    qualname = getattr(fn, "__qualname__", "")
    if not module or module == "__main__" or "<" in qualname or "." in qualname:
        return None
    mod = sys.modules.get(module)
    if mod is None or getattr(mod, qualname, None) is None:
        return None
    return module, qualname


def _body():
    text = _TEMPLATE.read_text()
    return text[text.index(_MARKER):]


def _module_source(name):
    """Source text of module `name`; OSError when it has none."""
    mod = sys.modules.get(name)
    path = getattr(mod, "__file__", None)
    if path is None:
        raise OSError(f"module {name!r} has no source file")
    return Path(path).read_bytes()


def _codes(code):
    """`code` and the code objects nested in it."""
    yield code
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _codes(const)


def _names(code):
    """Global names read by `code` and the code objects nested in it."""
    return {name for c in _codes(code) for name in c.co_names}


#: Opcodes that read an attribute of the object on the stack.
_ATTRIBUTE_OPS = ("LOAD_ATTR", "LOAD_METHOD")


def _attribute_chains(code):
    """{global name: {attribute chains}} read in `code`: ``a.b.c`` gives
    ``{"a": {("b", "c")}}`` (as numba resolves ``a.b.c`` at compile time)."""
    chains = {}
    for c in _codes(code):
        ops = [i for i in dis.get_instructions(c)
               if i.opname not in ("EXTENDED_ARG", "CACHE")]
        for k, ins in enumerate(ops):
            if ins.opname != "LOAD_GLOBAL":
                continue
            attrs = []
            for nxt in ops[k + 1:]:
                if nxt.opname not in _ATTRIBUTE_OPS:
                    break
                attrs.append(nxt.argval)
            if attrs:
                chains.setdefault(ins.argval, set()).add(tuple(attrs))
    return chains


def _entered(module):
    """Whether the key follows attributes of `module` (not NumPy, numba or
    the standard library, whose versions are in the key)."""
    top = module.__name__.split(".")[0]
    return top not in ("numpy", "numba", "llvmlite") and \
        top not in sys.stdlib_module_names


def _value_digest(value):
    import numpy as np
    if isinstance(value, _VALUE_TYPES):
        return f"{type(value).__name__}:{value!r}".encode()
    if isinstance(value, np.ndarray):
        return str((value.dtype, value.shape)).encode() + value.tobytes()
    if isinstance(value, np.generic):
        return f"{type(value).__name__}:{value!r}".encode()
    if isinstance(value, tuple) and len(value) < 1000:
        return b"(" + b",".join(_value_digest(v) for v in value) + b")"
    if isinstance(value, types.ModuleType):
        return f"module:{value.__name__}".encode()
    return f"object:{type(value).__module__}.{type(value).__qualname__}".encode()


def _hash_value(value, h, seen_fns, seen_modules):
    """Hash a global's value: follow a function, digest anything else."""
    if isinstance(getattr(value, "py_func", value), types.FunctionType):
        _reached(value, h, seen_fns, seen_modules)
    else:
        h.update(_value_digest(value))


def _follow(module, chain, h, seen_fns, seen_modules):
    """Hash what ``module.a.b...`` (`chain`) names, as far as it goes
    through modules."""
    value = module
    for depth, attr in enumerate(chain):
        if not (isinstance(value, types.ModuleType) and _entered(value)):
            return
        value = getattr(value, attr, None)
        h.update(f"attribute {'.'.join(chain[:depth + 1])}=".encode())
        if not isinstance(value, types.ModuleType):
            _hash_value(value, h, seen_fns, seen_modules)
            return
        h.update(_value_digest(value))


def _reached(fn, h, seen_fns, seen_modules):
    """Hash the modules and globals the Python function `fn` reaches."""
    fn = getattr(fn, "py_func", fn)
    if fn in seen_fns or not isinstance(fn, types.FunctionType):
        return
    seen_fns.add(fn)
    if fn.__module__ not in seen_modules:
        seen_modules.add(fn.__module__)
        h.update(f"module {fn.__module__}\n".encode())
        h.update(_module_source(fn.__module__))
    h.update(f"function {fn.__module__}.{fn.__qualname__}\n".encode())
    for cell in fn.__closure__ or ():
        _hash_value(cell.cell_contents, h, seen_fns, seen_modules)
    chains = _attribute_chains(fn.__code__)
    for name in sorted(_names(fn.__code__)):
        if name not in fn.__globals__:
            continue
        value = fn.__globals__[name]
        h.update(f"global {name}=".encode())
        _hash_value(value, h, seen_fns, seen_modules)
        if isinstance(value, types.ModuleType):
            for chain in sorted(chains.get(name, ())):
                _follow(value, chain, h, seen_fns, seen_modules)


def kernel_key(fields, n, m, nb=0, pattern=None):
    """Hex key of everything compiled into the kernel of `fields`.

    Parameters
    ----------
    fields : numba dispatcher or function
        The platform's ``fields``.
    n, m : int
        Posture and control sizes.
    nb : int
        Number of basis functions compiled in; 0: a run-time size.
    pattern : tuple or None
        The sparsity pattern of :func:`sparsity` (None: every entry).

    Returns
    -------
    str
        SHA-256 over the generated source, the versions of mobman, numba,
        NumPy and Python, and (see ``_reached``) the source of every
        module whose functions `fields` calls, directly or through module
        attributes (``helpers.scale()``), and the values of the globals and
        module attributes they read. Raises ``OSError`` when a source is
        missing.
    """
    h = hashlib.sha256()
    h.update(_header(n, m, nb, pattern, True).encode() + _body().encode())
    h.update(_versions())
    _reached(fields, h, set(), set())
    return h.hexdigest()


def _versions():
    """The versions of mobman, numba, NumPy and Python, as the keys hash
    them (this module's kernels, :mod:`mobman.compiled_loop`'s loops)."""
    import numba
    import numpy as np

    from . import __version__
    return (f"mobman {__version__} numba {numba.__version__} numpy "
            f"{np.__version__} python {sys.version}\n").encode()


def _generated(module, name, n, m, nb, pattern=None):
    return (f'"""RK4 kernel for {module}.{name}; generated by mobman.kernel."""\n'
            f"import numba\nimport numpy as np\n"
            f"from {module} import {name} as _fields\n"
            + _header(n, m, nb, pattern, True) + _body())


def _stem(module, name, key):
    return f"rk4_{module.replace('.', '_')}_{name}_{key[:16]}"


def _load_file(module, name, key, sizes):
    stem = _stem(module, name, key)
    path = cache_dir() / f"{stem}.py"
    src = _generated(module, name, *sizes)
    try:
        current = path.read_text()
    except (OSError, UnicodeDecodeError):
        current = None
    if current != src:   # missing, truncated or edited: (re)write it
        if current is not None or path.exists():
            warnings.warn(f"mobman: kernel cache file {path} is damaged; "
                          "rewriting it", CacheWarning, stacklevel=5)
        write_bytes(path, src)
    return _import_kernel(path, stem)


def _import_kernel(path, stem):
    """Import (numba loads or compiles) the kernel module at `path`."""
    return _import_generated(path, f"mobman_kernel_{stem}", _guard_first_calls)


def _import_generated(path, modname, guard):
    """The generated module at `path` as ``sys.modules[modname]``, imported
    once (numba's cache finds a module by name), then ``guard(module)``;
    a failed import leaves no entry behind. Also the compiled plan loop's
    (:mod:`mobman.compiled_loop`)."""
    mod = sys.modules.get(modname)
    if mod is None:
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[modname] = mod
        try:
            spec.loader.exec_module(mod)   # loads or compiles (eager signature)
        except BaseException:
            del sys.modules[modname]
            raise
        guard(mod)
    return mod


def _guard_first_calls(mod):
    """The functions a kernel compiles on their first call (the adjoint
    sweep's, ``_on_first_call`` of the template) load after the import,
    outside the repair of :func:`_cached_kernel`: :func:`guarded_cache`
    makes an unreadable cache file of theirs a miss (a warning, the files
    removed, a recompilation)."""
    for value in vars(mod).values():
        if hasattr(value, "dispatcher"):
            guarded_cache(value.dispatcher)


def _purge(module, name, key):
    """Remove the generated file of a kernel and numba's cache files of it."""
    stem = _stem(module, name, key)
    folder = cache_dir()
    modname = f"mobman_kernel_{stem}"
    sys.modules.pop(modname, None)
    for path in [folder / f"{stem}.py", *folder.glob(f"__pycache__/{stem}.*")]:
        try:
            path.unlink()
        except OSError:
            pass


def _compile_in_memory(fields, sizes):
    import numba
    import numpy as np
    mod = types.ModuleType("mobman_kernel_in_memory")
    mod.__dict__.update(numba=numba, np=np, _fields=fields)
    exec(compile(_header(*sizes, False) + _body(), str(_TEMPLATE), "exec"),
         mod.__dict__)
    return mod


# --- numba's cache: misses instead of exceptions, read-only folders ---------


@functools.cache
def _guarded_class():
    from numba.core.caching import FunctionCache

    class GuardedCache(FunctionCache):
        """numba's FunctionCache; unreadable files are a miss, a failed
        save a warning (the compiled function stays in memory)."""

        guard_load = True

        def _where(self):
            return f"numba cache of {self._py_func.__qualname__} in {self._cache_path}"

        def load_overload(self, sig, target_context):
            if not self.guard_load:
                return super().load_overload(sig, target_context)
            try:
                return super().load_overload(sig, target_context)
            except Exception as exc:
                self._remove_files()
                warnings.warn(f"mobman: {self._where()} unusable "
                              f"({_one_line(exc)}); recompiling", CacheWarning,
                              stacklevel=2)
                return None

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            except Exception as exc:
                warnings.warn(f"mobman: {self._where()} cannot be saved "
                              f"({_one_line(exc)}); compiled in memory for "
                              "this process", CacheWarning, stacklevel=2)

        def _remove_files(self):
            files = self._cache_file
            stem = files._index_name[:-len(".nbi")]
            for path in [Path(files._index_path),
                         *Path(self._cache_path).glob(f"{stem}.*.nbc")]:
                try:
                    path.unlink()
                except OSError:
                    pass

    return GuardedCache


def guarded_cache(dispatcher, guard_load=True):
    """Give a ``cache=True`` numba dispatcher a cache that cannot raise.

    Parameters
    ----------
    dispatcher : numba dispatcher
        Compiled lazily (no signature given), not yet called.
    guard_load : bool
        Whether unreadable cache files are a miss with a
        :class:`~mobman.errors.CacheWarning` (they are then removed and
        rewritten after the recompilation); a failed save is always a
        warning.

    Returns
    -------
    The same dispatcher.
    """
    cache = _guarded_class()(dispatcher.py_func)
    cache.guard_load = guard_load
    dispatcher._cache = cache
    return dispatcher


@functools.cache
def _register_read_only_locator():
    from numba.core import caching

    class ReadOnlyLocator(caching.InTreeCacheLocator):
        """The ``__pycache__`` of a kernel folder in :data:`_READ_ONLY`,
        accepted without the write test of numba's locators."""

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.dirname(os.path.abspath(py_file)) not in _READ_ONLY:
                return None
            self = cls(py_func, py_file)
            return self if os.path.isdir(self.get_cache_path()) else None

        def ensure_cache_path(self):
            if not os.path.isdir(self.get_cache_path()):
                raise FileNotFoundError(self.get_cache_path())

    caching.CacheImpl._locator_classes.insert(0, ReadOnlyLocator)


@functools.cache
def _save_guarded_class():
    class SaveGuarded(_guarded_class()):
        guard_load = False      # a broken kernel file: purged and rebuilt

    return SaveGuarded


@contextlib.contextmanager
def _guarded_numba_caches():
    """numba's dispatchers created meanwhile get a cache whose failed save
    is a warning (the kernel modules compile eagerly, at import)."""
    from numba.core import dispatcher

    previous = dispatcher.FunctionCache
    dispatcher.FunctionCache = _save_guarded_class()
    try:
        yield
    finally:
        dispatcher.FunctionCache = previous


def _writable(folder):
    try:
        check_writable(folder)
    except OSError as exc:
        return exc
    return None


def _read_only_kernel(fields, where, key, sizes, reason):
    """The kernel from a read-only folder, or None (with a warning)."""
    folder = cache_dir()
    stem = _stem(*where, key)
    path = folder / f"{stem}.py"
    try:
        valid = (path.read_text() == _generated(*where, *sizes)
                 and any((folder / "__pycache__").glob(f"{stem}.*.nbi")))
    except (OSError, UnicodeDecodeError):
        valid = False
    what = f"mobman: kernel cache folder {folder} is not writable ({_one_line(reason)})"
    if not valid:
        warnings.warn(f"{what} and holds no kernel for {where[0]}.{where[1]}; "
                      "compiling in memory", CacheWarning, stacklevel=4)
        return None
    _register_read_only_locator()
    _READ_ONLY.add(os.path.abspath(folder))
    try:
        with _guarded_numba_caches():
            return _import_kernel(path, stem)
    except Exception as exc:
        warnings.warn(f"{what} and its kernel for {where[0]}.{where[1]} is "
                      f"unusable ({_one_line(exc)}); compiling in memory",
                      CacheWarning, stacklevel=4)
        return None


def _cached_kernel(fields, sizes):
    """The on-disk kernel of an importable `fields`, or None (in memory)."""
    where = _importable(fields.py_func)
    if where is None:
        return None
    try:
        key = kernel_key(fields, *sizes)
    except OSError:   # a source file is missing: the key cannot be trusted
        return None
    reason = _writable(cache_dir())
    if reason is not None:
        if cache_dir().is_dir():
            return _read_only_kernel(fields, where, key, sizes, reason)
        warnings.warn(f"mobman: kernel cache folder {cache_dir()} unusable "
                      f"({_one_line(reason)}); compiling in memory",
                      CacheWarning, stacklevel=3)
        return None
    for attempt in range(2):
        try:
            with _guarded_numba_caches():
                return _load_file(*where, key, sizes)
        except Exception as exc:
            what = (f"mobman: kernel cache for {where[0]}.{where[1]} in "
                    f"{cache_dir()} unusable ({_one_line(exc)})")
            _purge(*where, key)
            warnings.warn(what + ("; rebuilding" if attempt == 0 else
                                  "; compiling in memory"), CacheWarning,
                          stacklevel=4)
    return None


def rk4_for(platform, nb):
    """The RK4 kernels for `platform` with `nb` basis functions per input.

    Parameters
    ----------
    platform : mobman.model.Platform
    nb : int
        Number of basis functions per control input. Not compiled in
        (unless :data:`SPECIALISE_NB`): the same kernel serves every `nb`
        (it reads ``lam.shape[1]``).

    Returns
    -------
    module-like
        With functions ``rk4`` (general), ``rk4_states`` and
        ``rk4_sensitivities``, the adjoint sweep's (``rk4_tape``,
        ``rk4_costates``, and on the platform's :func:`sparsity` pattern
        ``rk4_sparse_tape``, ``rk4_sparse_costates``); see
        ``mobman/kernel_template.py``.
    """
    fields = platform.fields
    sizes = (platform.n, platform.m, int(nb) if SPECIALISE_NB else 0,
             sparsity(platform))
    kernel = _KERNELS.get((fields, *sizes))
    if kernel is None:
        kernel = _cached_kernel(fields, sizes)
        if kernel is None:
            kernel = _compile_in_memory(fields, sizes)
        _KERNELS[(fields, *sizes)] = kernel
    return kernel

