"""Python ``ast`` -> C99 for the typed subset in which the compiled kernels are written.

The kernels of :mod:`pp3rss.fast` are numba functions written in a small subset of Python:
scalar float and int arithmetic, the math functions, records (namedtuples of scalars and of
records), tuples returned and unpacked, small arrays of constant shape, ``for`` loops over
``range`` or over a literal tuple, ``if``/``else``, conditional expressions, and inline helper
functions.  :class:`Translator` turns a kernel and every function it calls into C, with the
kernel's own source as the only description of the physics: a change of a kernel reaches the
numba code and the C alike (the tests compare both with the numpy reference).

How each construct maps (numba's semantics where C's differ):

- types are inferred as numba does, per call: every function is specialised for the types of
  its arguments (``double``/``float`` for floats, ``int`` for ints and booleans, a C struct per
  record type and per tuple type, arrays with their shape); a local has one type (an int
  assigned a float becomes a float);
- a function becomes a ``static`` C function returning its value (a struct for a tuple or a
  record), ``void`` without a value; locals are declared at its top;
- ``a / b`` is a true division (ints are converted), ``min``/``max`` are numba's selects
  (``max(a, b)`` = ``b > a ? b : a``), ``abs``, ``sqrt``, ``atan2``, ... are libm's (``sqrtf``
  ... in float), ``isfinite``, ``np.inf``, ``np.nan`` C99's;
- names of the kernels' modules (constants, offsets of the layouts as ``OFF.g``) become
  literals; ``overrides`` replaces module constants by name (the chunk width of a batch kernel
  for a one-state C function, tolerances of the float variant);
- ``np.empty``/``np.zeros`` of a constant shape become local arrays; ``x.shape[k]`` and
  ``len`` of a record are literals; a loop over a literal tuple is unrolled;
- the constants record of :func:`pp3rss.fast.record.unpack` is the constants vector itself
  (``c.a`` is ``c[0]``).

Anything else raises :class:`TranslationError` naming the file, line and construct, so that a
kernel written outside the subset fails the code generation (and its test) instead of giving
wrong C.
"""
from __future__ import annotations

import ast
import inspect
import math
import textwrap
import types

import numpy as np

from ..errors import Pp3rssError


class TranslationError(Pp3rssError):
    """A kernel uses a construct the translator does not handle (file:line: what)."""


# --- types ---------------------------------------------------------------------------------------

F = "f"         # a float (double, or float in the --float variant)
I = "i"         # an int or a bool  # noqa: E741


class Arr:
    """An array of ``dtype`` (F or I) and constant ``shape``; ``const`` if read-only."""

    def __init__(self, dtype, shape, const=False):
        self.dtype, self.shape, self.const = dtype, tuple(int(s) for s in shape), const

    def key(self):
        return ("arr", self.dtype, self.shape, self.const)


class CRec:
    """The constants vector read as a record (:func:`pp3rss.fast.record.unpack`): fields are
    elements, ``fields`` the record's names in order."""

    def __init__(self, fields, size, const=True):
        self.fields, self.size, self.const = tuple(fields), size, const

    def key(self):
        return ("crec", self.fields)


class Struct:
    """A record (namedtuple class ``cls``) or a tuple (``cls`` None) with field types."""

    def __init__(self, cls, types_, cname):
        self.cls, self.types, self.cname = cls, tuple(types_), cname

    @property
    def fields(self):
        return self.cls._fields if self.cls is not None else tuple(
            f"f{k}" for k in range(len(self.types)))

    def key(self):
        return ("struct", self.cname)


def tkey(t):
    return t if t is None or isinstance(t, str) else t.key()


def unify(a, b, where):
    """The common type of two values stored in one place: F wins over I."""
    if a is None:
        return b
    if tkey(a) == tkey(b):
        return a
    if {a, b} == {F, I}:
        return F
    raise TranslationError(f"{where}: one name holds values of two types")


C_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "_Bool", "_Complex", "_Imaginary",
    # <math.h> names a local must not shadow
    "j0", "j1", "jn", "y0", "y1", "yn", "gamma", "signgam", "exp", "log", "sin", "cos", "tan",
    "sqrt", "fabs", "floor", "ceil", "pow", "atan2", "acos", "asin", "atan", "hypot", "fmin",
    "fmax", "copysign", "round", "trunc", "isnan", "isinf", "isfinite", "NAN", "INFINITY", "I",
    "main", "abs", "erf", "lgamma", "tgamma", "fma", "modf", "frexp", "ldexp", "remainder",
    "nan", "rint", "sinh", "cosh", "tanh", "expm1", "log1p", "cbrt", "exp2", "log2", "log10",
}

#: Python math functions and their C names (double; float adds "f")
MATH = {"sqrt": "sqrt", "atan2": "atan2", "acos": "acos", "asin": "asin", "atan": "atan",
        "sin": "sin", "cos": "cos", "tan": "tan", "floor": "floor", "ceil": "ceil",
        "copysign": "copysign", "hypot": "hypot", "exp": "exp", "log": "log", "fabs": "fabs"}


def _math_fn(f):
    """The C name of a math function object, or None."""
    for name in MATH:
        if f is getattr(math, name, None):
            return name
    return None


# --- the translator -------------------------------------------------------------------------------

class Func:
    """One specialisation of a Python function: its C name, parameter types and return type."""

    def __init__(self, py, cname, ptypes):
        self.py, self.cname, self.ptypes = py, cname, ptypes
        self.ret = None         # None (void), a type
        self.code = None


class Translator:
    """Translate kernels into one C unit: ``function(kernel, argument types)`` returns the C
    name of its specialisation (translating every function it calls); :meth:`source` the
    structs and functions in dependency order.

    real : "double" or "float"; prefix : of every C name the unit defines (all ``static``);
    specials : {python function: callable(arg types) -> type} for functions handled as the
    identity (numba intrinsics such as :func:`pp3rss.fast.record.unpack`); overrides :
    {(module name, global name): value} replacing module constants.
    """

    def __init__(self, real="double", prefix="pp_", specials=None, overrides=None):
        self.real, self.prefix = real, prefix
        self.specials = dict(specials or {})
        self.overrides = dict(overrides or {})
        import importlib
        for mod, name in self.overrides:         # a renamed constant must not pass silently
            if not hasattr(importlib.import_module(mod), name):
                raise TranslationError(f"the override {mod}.{name} names no constant of {mod}")
        self.funcs = {}         # (py function, type keys) -> Func
        self.order = []         # Funcs in definition order (callees first)
        self.structs = {}       # (cls, type keys) -> Struct
        self.struct_order = []
        self.names = set()
        self.helpers = {}       # C name -> code of the min/max helpers used

    def minmax(self, which, t):
        """The C helper of numba's ``min``/``max`` of two values of type t: the second if it
        compares below (above) the first, else the first (NaN: as Python and numba)."""
        ct = self.ctype(t)
        name = f"{self.prefix}{which}_{t}"
        if name not in self.helpers:
            sym = "<" if which == "min" else ">"
            self.helpers[name] = (f"static {ct} {name}({ct} a, {ct} b)\n"
                                  f"{{\n    return b {sym} a ? b : a;\n}}\n")
        return name

    # -- names and types ----------------------------------------------------------------------

    def _unique(self, base):
        name, k = base, 2
        while name in self.names:
            name, k = f"{base}_{k}", k + 1
        self.names.add(name)
        return name

    def struct(self, cls, types_):
        key = (cls, tuple(tkey(t) for t in types_))
        s = self.structs.get(key)
        if s is None:
            base = cls.__name__ if cls is not None else "tuple" + "".join(
                t if isinstance(t, str) else "s" for t in types_)
            s = Struct(cls, types_, self._unique(self.prefix + base))
            self.structs[key] = s
            self.struct_order.append(s)
        return s

    def ctype(self, t):
        if t == F:
            return self.real
        if t == I:
            return "int"
        if isinstance(t, Struct):
            return t.cname
        raise TypeError(t)

    def decl(self, t, name):
        """A C declaration of ``name`` of type ``t`` (arrays with their dimensions)."""
        if isinstance(t, Arr):
            base = ("const " if t.const else "") + self.ctype(t.dtype)
            return base + " " + name + "".join(f"[{n}]" for n in t.shape)
        if isinstance(t, CRec):
            return f"const {self.real} {name}[{t.size}]"
        return f"{self.ctype(t)} {name}"

    def literal(self, v):
        if isinstance(v, (bool, np.bool_)):
            return "1" if v else "0"
        if isinstance(v, (int, np.integer)):
            return str(int(v))
        v = float(v)
        if math.isnan(v):
            return "NAN"
        if math.isinf(v):
            return "INFINITY" if v > 0 else "(-INFINITY)"
        r = repr(v)
        if "e" not in r and "." not in r:
            r += ".0"
        if self.real == "float":
            if abs(v) > 3.4e38:
                raise TranslationError(f"the constant {r} is out of the range of float")
            if v != 0.0 and abs(v) < 1.17549435e-38:
                r = "1.17549435e-38" if v > 0 else "-1.17549435e-38"    # FLT_MIN: a guard
            return r + "f"
        return r

    # -- functions ------------------------------------------------------------------------------

    def function(self, fn, ptypes):
        """The C name of ``fn`` specialised for the parameter types ``ptypes``."""
        py = getattr(fn, "py_func", fn)
        key = (py, tuple(tkey(t) for t in ptypes))
        f = self.funcs.get(key)
        if f is not None:
            if f.code is None:
                raise TranslationError(f"{py.__name__}: recursion is outside the subset")
            return f
        mod = py.__module__.rsplit(".", 1)[-1]
        f = Func(py, self._unique(f"{self.prefix}{mod}_{py.__name__}"), list(ptypes))
        self.funcs[key] = f
        _FunctionBody(self, f).translate()
        self.order.append(f)
        return f

    def source(self):
        """Struct definitions and functions, callees first."""
        out = []
        for s in self.struct_order:
            fields = "".join(f"    {self.decl(t, n)};\n" for t, n in zip(s.types, s.fields))
            what = s.cls.__name__ if s.cls is not None else "tuple"
            out.append(f"typedef struct {{  /* {what} */\n{fields}}} {s.cname};\n")
        out.extend(self.helpers.values())
        for f in self.order:
            out.append(f.code)
        return "\n".join(out)


class _Var:
    def __init__(self, t):
        self.t = t


class _FunctionBody:
    """The translation of one specialised function (two passes: the first infers the locals'
    types, the second emits the code with them)."""

    def __init__(self, tr: Translator, f: Func):
        self.tr, self.f = tr, f
        py = f.py
        try:
            src = textwrap.dedent(inspect.getsource(py))
            self.file = inspect.getsourcefile(py)
            self.line0 = inspect.getsourcelines(py)[1] - 1
        except (OSError, TypeError) as exc:
            raise TranslationError(f"{py.__qualname__}: no Python source ({exc})") from None
        tree = ast.parse(src)
        node = tree.body[0]
        if not isinstance(node, ast.FunctionDef):
            raise TranslationError(f"{py.__qualname__}: not a function definition")
        self.node = node
        self.glob = py.__globals__
        self.modname = py.__module__
        a = node.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs:
            self.error(node, "default, keyword-only or variable arguments")
        self.params = [x.arg for x in a.args]
        if len(self.params) != len(f.ptypes):
            self.error(node, f"a call with {len(f.ptypes)} arguments for "
                             f"{len(self.params)} parameters")

    def error(self, node, what):
        line = self.line0 + getattr(node, "lineno", 1)
        raise TranslationError(f"{self.file}:{line}: {what} is outside the translatable subset "
                               f"of pp3rss.codegen.translate (in {self.f.py.__qualname__})")

    # -- driver -----------------------------------------------------------------------------------

    def translate(self):
        self.locals = {}
        prev = None
        for _ in range(6):
            self.tmp = 0
            self.ret = None
            self.has_ret = False
            self.vars = {n: _Var(t) for n, t in zip(self.params, self.f.ptypes)}
            self.alias = {}
            self.reads = set()
            for n, t in self.locals.items():
                self.vars.setdefault(n, _Var(t))
            body = self.block(self.node.body, 1)
            sig = ({n: tkey(v.t) for n, v in self.vars.items()}, tkey(self.ret))
            if sig == prev:
                break
            prev = sig
            self.locals = {n: v.t for n, v in self.vars.items() if n not in self.params}
            self.f.ret = self.ret
        else:
            self.error(self.node, "types that do not settle")
        self.f.ret = self.ret
        tr = self.tr
        rtype = "void" if self.ret is None else tr.ctype(self.ret)
        params = ", ".join(tr.decl(t, self.cn(n)) for n, t in zip(self.params, self.f.ptypes))
        decls = ""
        for n, v in self.vars.items():
            if n in self.params or v.t is None or n in self.arrays or n in self.alias:
                continue
            # zero-initialised: a local assigned in branches only is never read undefined,
            # and the compiler sees that (-Wmaybe-uninitialized); the stores are dead code
            init = "{0}" if isinstance(v.t, Struct) else "0"
            decls += f"    {tr.decl(v.t, self.cn(n))} = {init};\n"
        decls += "".join(f"    {self.arrays[n]};\n" for n in self.arrays)
        # the kernels' Python may leave a parameter or a local unread (numba does not mind)
        decls += "".join(f"    (void){self.cn(n)};\n" for n in list(self.vars)
                         if n not in self.reads and n not in self.alias
                         and self.vars[n].t is not None)
        doc = ast.get_docstring(self.node)
        first = (doc or "").strip().split("\n")[0]
        rel = self.file.replace("\\", "/").split("/src/")[-1]
        head = (f"/* {rel}:{self.line0 + self.node.lineno} {self.f.py.__name__}: "
                f"{first.replace('*/', '* /')} */\n")
        self.f.code = (f"{head}static {rtype} {self.f.cname}({params or 'void'})\n{{\n"
                       f"{decls}{body}}}\n")

    def alias_source(self, name):
        code = self.alias[name]
        for n in self.vars:
            if self.cn(n) == code:
                return n
        return name

    def cn(self, name):
        """C name of a Python local."""
        return name + "_" if name in C_RESERVED or name.startswith("pp_") else name

    def newtmp(self):
        self.tmp += 1
        return f"pp_t{self.tmp}"

    # -- statements -------------------------------------------------------------------------------

    def block(self, stmts, ind):
        if ind == 1:
            self.arrays = {}
        return "".join(self.stmt(s, ind) for s in stmts)

    def stmt(self, s, ind):
        p = "    " * ind
        if isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
                return ""                                   # docstring
            if isinstance(s.value, ast.Call):
                code, _ = self.expr(s.value, allow_void=True)
                return f"{p}{code};\n"
            self.error(s, "an expression statement that is not a call")
        if isinstance(s, ast.Pass):
            return ""
        if isinstance(s, ast.Return):
            return self.ret_stmt(s, p)
        if isinstance(s, ast.Assign):
            out = ""
            if len(s.targets) > 1:                          # a = b = value
                code, t = self.expr(s.value)
                tmp = self.newtmp()
                out += f"{p}{{\n{p}    {self.tr.decl(t, tmp)} = {code};\n"
                for tg in s.targets:
                    out += self.assign(tg, tmp, t, p + "    ", s)
                return out + f"{p}}}\n"
            return self.assign_value(s.targets[0], s.value, p, s)
        if isinstance(s, ast.AugAssign):
            if not isinstance(s.target, (ast.Name, ast.Subscript)):
                self.error(s, "this augmented assignment")
            tcode, tt = self.expr(s.target)
            vcode, vt = self.expr(s.value)
            op = self.binop_symbol(s.op, s, tt, vt)
            if isinstance(s.target, ast.Name):
                v = self.vars[s.target.id]
                v.t = unify(v.t, F if F in (tt, vt) and not isinstance(s.op, ast.BitOr) else tt,
                            self.where(s))
            return f"{p}{tcode} {op}= {vcode};\n"
        if isinstance(s, ast.If):
            cond, _ = self.expr(s.test)
            out = f"{p}if ({strip(cond)}) {{\n" + self.block(s.body, ind + 1) + f"{p}}}"
            if s.orelse:
                out += " else {\n" + self.block(s.orelse, ind + 1) + f"{p}}}"
            return out + "\n"
        if isinstance(s, ast.For):
            return self.for_stmt(s, ind)
        if isinstance(s, ast.While):
            if s.orelse:
                self.error(s, "while ... else")
            cond, _ = self.expr(s.test)
            return f"{p}while ({strip(cond)}) {{\n" + self.block(s.body, ind + 1) + f"{p}}}\n"
        if isinstance(s, ast.Break):
            return f"{p}break;\n"
        if isinstance(s, ast.Continue):
            return f"{p}continue;\n"
        self.error(s, f"the statement {type(s).__name__}")

    def where(self, node):
        return f"{self.file}:{self.line0 + getattr(node, 'lineno', 1)}"

    def ret_stmt(self, s, p):
        if s.value is None:
            if self.has_ret and self.ret is not None:
                self.error(s, "a return without a value where others return one")
            self.has_ret = True
            return f"{p}return;\n"
        if isinstance(s.value, ast.Tuple):
            parts = [self.expr(e) for e in s.value.elts]
            t = self.struct_of(None, [pt for _, pt in parts], s)
            code = self.compound(t, [c for c, _ in parts])
        else:
            code, t = self.expr(s.value)
        if self.has_ret and self.ret is None:
            self.error(s, "a return with a value where others return none")
        self.has_ret = True
        self.ret = self.unify_ret(self.ret, t, s)
        return f"{p}return {strip(code)};\n"

    def unify_ret(self, a, b, node):
        if a is None or tkey(a) == tkey(b):
            return b
        if isinstance(a, Struct) and isinstance(b, Struct) and a.cls is b.cls and len(
                a.types) == len(b.types):
            return self.tr.struct(a.cls, [unify(x, y, self.where(node))
                                          for x, y in zip(a.types, b.types)])
        return unify(a, b, self.where(node))

    def struct_of(self, cls, types_, node):
        for t in types_:
            if isinstance(t, (Arr, CRec)) or t is None:
                self.error(node, "an array in a tuple or record")
        return self.tr.struct(cls, types_)

    def compound(self, t, codes):
        """A C99 compound literal of struct type t (each value converted to its field)."""
        vals = []
        for c, ft in zip(codes, t.types):
            vals.append(f"({self.tr.ctype(ft)})({strip(c)})" if ft in (F, I) else strip(c))
        return f"(({t.cname}){{{', '.join(vals)}}})"

    def assign_value(self, target, value, p, node):
        if isinstance(target, ast.Tuple):
            n = len(target.elts)
            if isinstance(value, ast.Tuple):                # a, b = x, y: both sides first
                if len(value.elts) != n:
                    self.error(node, "an unpacking of the wrong length")
                parts = [self.expr(e) for e in value.elts]
                out = f"{p}{{\n"
                tmps = []
                for c, t in parts:
                    tmp = self.newtmp()
                    tmps.append((tmp, t))
                    out += f"{p}    {self.tr.decl(t, tmp)} = {strip(c)};\n"
                for tg, (tmp, t) in zip(target.elts, tmps):
                    out += self.assign(tg, tmp, t, p + "    ", node)
                return out + f"{p}}}\n"
            code, t = self.expr(value)
            if not isinstance(t, Struct) or len(t.types) != n:
                self.error(node, "an unpacking of a value that is not a tuple of that length")
            tmp = self.newtmp()
            out = f"{p}{{\n{p}    {t.cname} {tmp} = {strip(code)};\n"
            for tg, fname, ft in zip(target.elts, t.fields, t.types):
                out += self.assign(tg, f"{tmp}.{fname}", ft, p + "    ", node)
            return out + f"{p}}}\n"
        if isinstance(target, ast.Name) and isinstance(value, ast.Call) and \
                self.is_alloc(value):
            return self.alloc(target.id, value, p, node)
        code, t = self.expr(value)
        return self.assign(target, code, t, p, node)

    def assign(self, target, code, t, p, node):
        """``target = code`` (C) of type t."""
        if isinstance(target, ast.Name):
            name = target.id
            if name == "_":
                return ""
            if name in self.params:
                pt = self.vars[name].t
                if pt not in (F, I) or tkey(unify(pt, t, self.where(node))) != tkey(pt):
                    self.error(node, f"an assignment of another type to the parameter {name}")
                return f"{p}{self.cn(name)} = {strip(code)};\n"     # (passed by value)
            if isinstance(t, (Arr, CRec)):
                if not code.isidentifier() or (name in self.alias and self.alias[name] != code):
                    self.error(node, "an array bound to a second name")
                self.alias[name] = code                     # c = unpack(cst): cst itself
                self.vars[name] = _Var(t)
                return ""
            v = self.vars.get(name)
            if v is None:
                v = self.vars[name] = _Var(t)
            else:
                v.t = unify(v.t, t, self.where(node))
            return f"{p}{self.cn(name)} = {strip(code)};\n"
        if isinstance(target, ast.Subscript):
            tcode, tt = self.expr(target, store=True)
            return f"{p}{tcode} = {strip(code)};\n"
        self.error(node, f"an assignment to {type(target).__name__}")

    def is_alloc(self, call):
        f = self.resolve(call.func)
        return f is np.empty or f is np.zeros or f is np.full

    def alloc(self, name, call, p, node):
        """``name = np.empty(shape[, dtype])``, ``np.zeros``, ``np.full(shape, value[,
        dtype])``: a local array (filled where the statement is, for np.full)."""
        f = self.resolve(call.func)
        if not call.args:
            self.error(node, "an allocation without a shape")
        shape = self.const_value(call.args[0])
        shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
        args = list(call.args[1:])
        fill = None
        if f is np.full:
            if not args:
                self.error(node, "np.full without a value")
            fill = self.expr(args.pop(0))
        dtype = F if fill is None else fill[1]
        ints = (np.int64, np.int32, np.int8, np.bool_, int, bool)
        for d in [self.resolve(kw.value) for kw in call.keywords if kw.arg == "dtype"] + [
                self.resolve(a) for a in args]:
            dtype = I if d in ints else F
        if any(kw.arg != "dtype" for kw in call.keywords):
            self.error(node, "a keyword of an allocation other than dtype")
        t = Arr(dtype, shape)
        old = self.vars.get(name)
        if old is not None and (not isinstance(old.t, Arr) or old.t.key() != t.key()):
            self.error(node, f"the array {name} allocated twice")
        self.vars[name] = _Var(t)
        init = ""
        if f is np.zeros:
            init = " = " + "{" * len(shape) + "0" + "}" * len(shape)
        self.arrays[name] = self.tr.decl(t, self.cn(name)) + init
        if fill is None:
            return ""
        idx = []
        out, ind = "", p
        for n in shape:                                 # np.full: fill it here
            v = "_" + self.newtmp()
            self.vars[v] = _Var(I)
            self.reads.add(v)
            idx.append(v)
            out += f"{ind}for ({v} = 0; {v} < {n}; {v}++)\n"
            ind += "    "
        sub = "".join(f"[{v}]" for v in idx)
        return out + f"{ind}{self.cn(name)}{sub} = {strip(fill[0])};\n"

    def for_stmt(self, s, ind):
        p = "    " * ind
        if s.orelse:
            self.error(s, "for ... else")
        it = s.iter
        if isinstance(it, ast.Tuple):                       # unrolled over a literal tuple
            if any(isinstance(n, (ast.Break, ast.Continue)) for n in ast.walk(s)):
                self.error(s, "break or continue in a loop over a literal tuple")
            out = ""
            for e in it.elts:
                out += f"{p}{{\n" + self.assign_value(s.target, e, p + "    ", s)
                out += self.block(s.body, ind + 1) + f"{p}}}\n"
            return out
        if not (isinstance(it, ast.Call) and self.resolve(it.func) is range):
            self.error(s, "a loop over something else than range() or a literal tuple")
        if not isinstance(s.target, ast.Name):
            self.error(s, "a range loop with a target that is not a name")
        args = [self.expr(a) for a in it.args]
        if any(t != I for _, t in args):
            self.error(s, "range() of a value that is not an int")
        if len(args) == 1:
            start, stop, step = "0", args[0][0], 1
        else:
            start, stop = args[0][0], args[1][0]
            step = 1
            if len(args) == 3:
                step = self.const_value(it.args[2])
                if not isinstance(step, int) or step == 0:
                    self.error(s, "a range step that is not a constant int")
        name = s.target.id
        if name in self.params:
            self.error(s, f"the parameter {name} as a loop variable")
        if name == "_":
            var = "_" + self.newtmp()
            self.vars[var] = _Var(I)
            self.reads.add(var)
        else:
            v = self.vars.get(name)
            if v is None:
                self.vars[name] = _Var(I)
            else:
                v.t = unify(v.t, I, self.where(s))
            var = self.cn(name)
        end = "_" + self.newtmp()
        self.vars[end] = _Var(I)
        self.reads.add(end)
        cmp = "<" if step > 0 else ">"
        return (f"{p}{end} = {strip(stop)};\n"
                f"{p}for ({var} = {strip(start)}; {var} {cmp} {end}; {var} += {step}) {{\n"
                + self.block(s.body, ind + 1) + f"{p}}}\n")

    # -- names ------------------------------------------------------------------------------------

    def resolve(self, node):
        """The Python object a global name or attribute chain stands for (not a local)."""
        if isinstance(node, ast.Name):
            if node.id in self.vars:
                return _LOCAL
            key = (self.modname, node.id)
            if key in self.tr.overrides:
                return self.tr.overrides[key]
            if node.id in self.glob:
                return self.glob[node.id]
            import builtins
            if hasattr(builtins, node.id):
                return getattr(builtins, node.id)
            self.error(node, f"the unknown name {node.id}")
        if isinstance(node, ast.Attribute):
            base = self.resolve(node.value)
            if base is _LOCAL:
                return _LOCAL
            try:
                return getattr(base, node.attr)
            except AttributeError:
                self.error(node, f"the unknown attribute {node.attr}")
        return _LOCAL

    def const_value(self, node):
        """A Python constant (literal, module constant, tuple of them) at translation time."""
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Tuple):
            return tuple(self.const_value(e) for e in node.elts)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -self.const_value(node.operand)
        if isinstance(node, ast.BinOp):
            a, b = self.const_value(node.left), self.const_value(node.right)
            ops = {ast.Add: lambda: a + b, ast.Sub: lambda: a - b, ast.Mult: lambda: a * b}
            if type(node.op) in ops:
                return ops[type(node.op)]()
        if isinstance(node, ast.Subscript):
            if isinstance(node.value, ast.Attribute) and node.value.attr == "shape":
                _, st = self.expr(node.value)           # x.shape[k] of a local array
                return st[1][self.const_value(node.slice)]
            return self.const_value(node.value)[self.const_value(node.slice)]
        if isinstance(node, ast.Call) and self.resolve(node.func) is len:
            v = self.const_value(node.args[0])
            return len(v)
        v = self.resolve(node)
        if v is _LOCAL:
            self.error(node, "a value that is not a constant where one is needed")
        return v

    # -- expressions --------------------------------------------------------------------------

    def expr(self, e, store=False, allow_void=False):
        """(C code, type) of an expression."""
        if isinstance(e, ast.Constant):
            v = e.value
            if isinstance(v, bool):
                return ("1" if v else "0"), I
            if isinstance(v, int):
                return str(v), I
            if isinstance(v, float):
                return self.tr.literal(v), F
            self.error(e, f"the constant {v!r}")
        if isinstance(e, ast.Name):
            if e.id in self.vars:
                t = self.vars[e.id].t
                if t is None:
                    self.error(e, f"{e.id} read before it is assigned")
                if not store:
                    self.reads.add(e.id)
                if e.id in self.alias:
                    self.reads.add(self.alias_source(e.id))
                    return self.alias[e.id], t
                return self.cn(e.id), t
            return self.pyvalue(self.resolve(e), e)
        if isinstance(e, ast.Attribute):
            base = self.resolve(e.value)
            if base is _LOCAL:
                code, t = self.expr(e.value)
                if isinstance(t, CRec):
                    if e.attr not in t.fields:
                        self.error(e, f"the constant {e.attr}")
                    return f"{code}[{t.fields.index(e.attr)} /* {e.attr} */]", F
                if isinstance(t, Struct) and t.cls is not None:
                    if e.attr not in t.fields:
                        self.error(e, f"the field {e.attr}")
                    return f"{code}.{e.attr}", t.types[t.fields.index(e.attr)]
                if isinstance(t, Arr) and e.attr == "shape":
                    return None, ("shape", t.shape)
                self.error(e, f"the attribute {e.attr} of a {type(t).__name__}")
            return self.pyvalue(self.resolve(e), e)
        if isinstance(e, ast.Subscript):
            return self.subscript(e, store)
        if isinstance(e, ast.BinOp):
            a, ta = self.expr(e.left)
            b, tb = self.expr(e.right)
            if isinstance(e.op, ast.Pow):
                k = self.const_value(e.right)
                if k == 2 and ta in (F, I):
                    return f"({a} * {a})", ta
                self.error(e, "a power other than ** 2")
            op = self.binop_symbol(e.op, e, ta, tb)
            t = F if F in (ta, tb) else I
            if isinstance(e.op, ast.Div):
                t = F
                if ta == I and tb == I:
                    a = f"({self.tr.real})({strip(a)})"
            return f"({a} {op} {b})", t
        if isinstance(e, ast.UnaryOp):
            a, t = self.expr(e.operand)
            if isinstance(e.op, ast.Not):
                return f"(!{a})", I
            if isinstance(e.op, ast.USub):
                return f"(-{a})", t
            if isinstance(e.op, ast.UAdd):
                return a, t
            self.error(e, "the unary operator ~")
        if isinstance(e, ast.BoolOp):
            parts = [self.expr(v) for v in e.values]
            if any(t != I for _, t in parts):
                self.error(e, "and/or of values that are not booleans or ints")
            op = " && " if isinstance(e.op, ast.And) else " || "
            return "(" + op.join(c for c, _ in parts) + ")", I
        if isinstance(e, ast.Compare):
            parts = []
            left, _ = self.expr(e.left)
            ops = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
                   ast.NotEq: "!="}
            for op, right in zip(e.ops, e.comparators):
                if type(op) not in ops:
                    self.error(e, f"the comparison {type(op).__name__}")
                r, _ = self.expr(right)
                parts.append(f"{left} {ops[type(op)]} {r}")
                left = r
            return "(" + " && ".join(parts) + ")", I
        if isinstance(e, ast.IfExp):
            c, _ = self.expr(e.test)
            a, ta = self.expr(e.body)
            b, tb = self.expr(e.orelse)
            if ta in (F, I) and tb in (F, I):
                t = F if F in (ta, tb) else I
            elif tkey(ta) == tkey(tb):
                t = ta
            else:
                self.error(e, "a conditional expression of two types")
            return f"({strip(c)} ? {a} : {b})", t
        if isinstance(e, ast.Call):
            return self.call(e, allow_void)
        if isinstance(e, ast.Tuple):
            parts = [self.expr(x) for x in e.elts]
            t = self.struct_of(None, [pt for _, pt in parts], e)
            return self.compound(t, [c for c, _ in parts]), t
        self.error(e, f"the expression {type(e).__name__}")

    def binop_symbol(self, op, node, ta, tb):
        sym = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.BitOr: "|",
               ast.BitAnd: "&", ast.LShift: "<<"}.get(type(op))
        if sym is None:
            self.error(node, f"the operator {type(op).__name__} (// and % differ from C's)")
        if sym in ("|", "&", "<<") and (ta != I or tb != I):
            self.error(node, f"the bit operator {sym} on floats")
        return sym

    def pyvalue(self, v, node):
        """A module-level Python value as C: a number literal."""
        if isinstance(v, (bool, int, float, np.integer, np.floating, np.bool_)):
            t = F if isinstance(v, (float, np.floating)) else I
            return self.tr.literal(v), t
        self.error(node, f"the value {type(v).__name__} {getattr(node, 'id', '')}")

    def subscript(self, e, store):
        base = e.value
        idx = e.slice
        if isinstance(idx, ast.Slice) or (isinstance(idx, ast.Tuple) and any(
                isinstance(x, ast.Slice) for x in idx.elts)):
            self.error(e, "a slice")
        if isinstance(base, ast.Attribute) and base.attr == "shape":
            _, st = self.expr(base)
            k = self.const_value(idx)
            return str(st[1][k]), I
        bv = self.resolve(base)
        if bv is not _LOCAL:                      # a module-level tuple of numbers
            v = self.const_value(e)
            return self.pyvalue(v, e)
        code, t = self.expr(base)
        elts = idx.elts if isinstance(idx, ast.Tuple) else [idx]
        if isinstance(t, Struct):
            k = self.const_value(idx)
            if not isinstance(k, int) or not 0 <= k < len(t.types):
                self.error(e, "an index of a tuple that is not a constant in range")
            return f"{code}.{t.fields[k]}", t.types[k]
        if isinstance(t, (Arr, CRec)):
            ndim = len(t.shape) if isinstance(t, Arr) else 1
            if len(elts) != ndim:
                self.error(e, f"{len(elts)} indices of a {ndim}-dimensional array")
            out = code
            for x in elts:
                try:
                    k = self.const_value(x)
                    if isinstance(k, int) and k < 0:
                        self.error(e, "a negative index")
                except TranslationError:
                    pass
                xc, xt = self.expr(x)
                if xt != I:
                    self.error(e, "an index that is not an int")
                out += f"[{strip(xc)}]"
            if store and t.const:
                self.error(e, "a write to a read-only array")
            return out, (t.dtype if isinstance(t, Arr) else F)
        self.error(e, f"an index of a {type(t).__name__}")

    def call(self, e, allow_void):
        if e.keywords:
            self.error(e, "a call with keyword arguments")
        f = self.resolve(e.func)
        if f is _LOCAL:
            self.error(e, "a call of a local value")
        tr = self.tr
        suf = "f" if tr.real == "float" else ""
        if f in tr.specials:
            args = [self.expr(a) for a in e.args]
            return args[0][0], tr.specials[f]([t for _, t in args])
        if f is abs:
            a, t = self.expr(e.args[0])
            if t == I:
                return f"({a} < 0 ? -{a} : {a})", I
            return f"fabs{suf}({strip(a)})", F
        if f in (min, max):
            if len(e.args) < 2:
                self.error(e, "min or max of one argument")
            parts = [self.expr(a) for a in e.args]
            code, t = parts[0]
            for c, tc in parts[1:]:
                t = F if F in (t, tc) else I
                # numba's min/max: the next argument if it compares below (above), as Python
                helper = tr.minmax(f.__name__, t)
                code = f"{helper}({strip(code)}, {strip(c)})"
            return code, t
        if f is float:
            a, t = self.expr(e.args[0])
            return f"(({tr.real}){strip(a)})", F
        if f is len:
            if self.resolve(e.args[0]) is _LOCAL:
                _, t = self.expr(e.args[0])
                if not isinstance(t, Arr):
                    self.error(e, "len() of a local that is not an array")
                return str(t.shape[0]), I
            return str(self.const_value(e)), I
        if f is math.isfinite:
            a, _ = self.expr(e.args[0])
            return f"isfinite({strip(a)})", I
        if f is math.isnan:
            a, _ = self.expr(e.args[0])
            return f"isnan({strip(a)})", I
        name = _math_fn(f) if callable(f) else None
        if name is not None:
            args = [self.expr(a) for a in e.args]
            return f"{MATH[name]}{suf}(" + ", ".join(strip(c) for c, _ in args) + ")", F
        if isinstance(f, type) and issubclass(f, tuple) and hasattr(f, "_fields"):
            parts = [self.expr(a) for a in e.args]
            if len(parts) != len(f._fields):
                self.error(e, f"{f.__name__} with {len(parts)} fields")
            t = self.struct_of(f, [pt for _, pt in parts], e)
            return self.compound(t, [c for c, _ in parts]), t
        root = (getattr(f, "__module__", None) or "").split(".")[0]
        if root in ("numpy", "numba", "scipy", "math", "builtins"):
            self.error(e, f"a call of {root}.{getattr(f, '__name__', f)}")
        if isinstance(f, types.FunctionType) or hasattr(f, "py_func"):
            args = [self.expr(a) for a in e.args]
            fn = tr.function(f, [t for _, t in args])
            if fn.ret is None and not allow_void:
                self.error(e, f"the value of {fn.py.__name__}, which returns none")
            return f"{fn.cname}(" + ", ".join(strip(c) for c, _ in args) + ")", fn.ret
        self.error(e, f"a call of {getattr(f, '__name__', f)!r}")


class _Local:
    def __repr__(self):
        return "<local>"


_LOCAL = _Local()


def strip(code):
    """C code without one pair of enclosing parentheses, where they enclose it all."""
    if code.startswith("(") and code.endswith(")"):
        depth = 0
        for k, ch in enumerate(code):
            depth += ch == "("
            depth -= ch == ")"
            if depth == 0 and k < len(code) - 1:
                return code
        return code[1:-1]
    return code
