"""Malformed variants of the built-in model files, for fuzzing the loader.

A :class:`Case` is a built-in model (``prr``, ``five_bar``, or
``five_bar_yaml``: the five-bar URDF with its Extended-URDF YAML side file)
and a short list of :class:`Mutation` s applied in order. A mutation is an
operator and two integers; the integers pick the site (an element, an
attribute, a number, a name) and the operator's argument *modulo* the number
of candidates in the document as it is at that point, so every pair of
integers is a valid mutation and hypothesis shrinks towards the first site.

URDF operators: remove an attribute, replace one number of an attribute or
text (NaN, ±inf, ±1e300, 1e-300, 0, −1, 1e6, its negative, non-numbers),
or that number in every element of the same tag (every mass 0, every axis
component NaN),
remove or duplicate an element, give a name (``name``/``link`` attribute)
the value of another one, swap two names, change a joint or loop type.
YAML operators: remove a key, set a leaf (to a name of the URDF or to junk),
duplicate or remove a list entry, swap two leaves, replace a whole value.
Rendering is deterministic: the same case always gives the same files.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import yaml
from hypothesis import strategies as st
from lxml import etree

from prr_dyn.model.description import parse_xml_safely
from prr_dyn.model.mechanism import builtin_path

#: Built-in model → (URDF, YAML side file or None) in ``urdf/``.
BASES = {"prr": ("prr.urdf", None), "five_bar": ("five_bar.urdf", None),
         "five_bar_yaml": ("five_bar.urdf", "five_bar.yaml")}

#: Replacements of one number ("negate" flips its sign).
NUMBERS = ("nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-1", "1e6", "negate", "abc", "")

#: Replacements of a joint's or loop's ``type``.
TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar", "spherical",
         "3d", "6d", "screw", "")

#: Replacements of a YAML leaf besides the URDF's own names.
YAML_JUNK = (None, "", "nowhere", 0, -1.5, float("nan"), float("inf"), "3d", "6d", "xyz", [], {"k": 1})

URDF_OPS = ("drop_attribute", "number", "number_everywhere", "drop_element", "duplicate_element", "rename",
            "swap_names", "retype")
YAML_OPS = ("yaml_drop_key", "yaml_set_leaf", "yaml_duplicate_entry", "yaml_drop_entry",
            "yaml_swap_leaves", "yaml_replace_value")


@dataclass(frozen=True)
class Mutation:
    """``op`` applied at candidate ``site`` with argument ``arg`` (both modulo
    the number of candidates)."""
    op: str
    site: int
    arg: int


@dataclass(frozen=True)
class Case:
    """A built-in model and the mutations applied to its files, in order."""
    base: str
    mutations: tuple

    def render(self) -> tuple[str, str | None, list[str]]:
        """(URDF text, YAML text or None, one label per mutation)."""
        urdf_file, yaml_file = BASES[self.base]
        root = parse_xml_safely(builtin_path(urdf_file).read_bytes(), urdf_file)
        data = yaml.safe_load(builtin_path(yaml_file).read_text()) if yaml_file else None
        labels = []
        for m in self.mutations:
            if m.op in YAML_OPS:
                data, label = apply_yaml(data, m, _names(root))
            else:
                label = _apply_urdf(root, m)
            labels.append(label)
        urdf = etree.tostring(root, encoding="unicode")
        text = None if yaml_file is None else yaml.safe_dump(data, default_flow_style=None)
        return urdf, text, labels

    def as_dict(self) -> dict:
        return {"base": self.base, "mutations": [[m.op, m.site, m.arg] for m in self.mutations]}

    @staticmethod
    def from_dict(d: dict) -> Case:
        return Case(d["base"], tuple(Mutation(*m) for m in d["mutations"]))


# -- URDF ---------------------------------------------------------------------
def _elements(root) -> list:
    return [e for e in root.iter() if e is not root and isinstance(e.tag, str)]


def _describe(e) -> str:
    parts = []
    while e is not None and e.getparent() is not None:
        name = e.get("name") or e.get("link")
        parts.append(f"<{e.tag}{f' {name!r}' if name else ''}>")
        e = e.getparent()
    return "/".join(reversed(parts))


def _is_number(token: str) -> bool:
    try:
        float(token)
        return True
    except ValueError:
        return False


def _numeric_sites(root) -> list:
    """(element, attribute or None for the text, token index) of every number."""
    sites = []
    for e in [root, *_elements(root)]:
        fields = [(a, e.get(a)) for a in e.attrib] + [(None, e.text)]
        for key, value in fields:
            tokens = (value or "").split()
            if tokens and all(_is_number(t) for t in tokens):
                sites += [(e, key, i) for i in range(len(tokens))]
    return sites


def _name_sites(root) -> list:
    return [(e, a) for e in _elements(root) for a in ("name", "link") if e.get(a) is not None]


def _names(root) -> list:
    return sorted({e.get(a) for e, a in _name_sites(root)})


def _apply_urdf(root, m: Mutation) -> str:
    elements = _elements(root)
    if m.op == "drop_attribute":
        sites = [(e, a) for e in elements for a in e.attrib]
        e, a = sites[m.site % len(sites)]
        del e.attrib[a]
        return f"{_describe(e)} attribute {a!r} removed"
    if m.op == "number":
        sites = _numeric_sites(root)
        e, key, i = sites[m.site % len(sites)]
        tokens = (e.text if key is None else e.get(key)).split()
        new = NUMBERS[m.arg % len(NUMBERS)]
        tokens[i] = repr(-float(tokens[i])) if new == "negate" else new
        value = " ".join(tokens)
        if key is None:
            e.text = value
        else:
            e.set(key, value)
        return f"{_describe(e)} {key or 'text'} = {value!r}"
    if m.op == "number_everywhere":
        sites = _numeric_sites(root)
        e0, key, i = sites[m.site % len(sites)]
        new = NUMBERS[m.arg % len(NUMBERS)]
        for e in root.iter(e0.tag):
            tokens = (e.text if key is None else e.get(key) or "").split()
            if len(tokens) > i and _is_number(tokens[i]):
                tokens[i] = repr(-float(tokens[i])) if new == "negate" else new
                if key is None:
                    e.text = " ".join(tokens)
                else:
                    e.set(key, " ".join(tokens))
        return f"every <{e0.tag}> {key or 'text'}[{i}] = {new!r}"
    if m.op in ("drop_element", "duplicate_element"):
        e = elements[m.site % len(elements)]
        parent, label = e.getparent(), _describe(e)
        if m.op == "drop_element":
            parent.remove(e)
            return f"{label} removed"
        parent.insert(parent.index(e) + 1, copy.deepcopy(e))
        return f"{label} duplicated"
    if m.op in ("rename", "swap_names"):
        sites = _name_sites(root)
        (e1, a1), (e2, a2) = sites[m.site % len(sites)], sites[m.arg % len(sites)]
        v1, v2 = e1.get(a1), e2.get(a2)
        label = f"{_describe(e1)} {a1} {v1!r} -> {v2!r}"
        if m.op == "swap_names":
            label += f", {_describe(e2)} {a2} {v2!r} -> {v1!r}"
            e2.set(a2, v1)
        e1.set(a1, v2)
        return label
    if m.op == "retype":
        sites = [e for e in elements if e.tag in ("joint", "loop") and e.get("type") is not None]
        e = sites[m.site % len(sites)]
        e.set("type", TYPES[m.arg % len(TYPES)])
        return f"{_describe(e)} type -> {e.get('type')!r}"
    raise ValueError(f"unknown mutation operator {m.op!r}")


# -- YAML ---------------------------------------------------------------------
def _leaves(node, path=()) -> list:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaves(v, path + (k,))]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _leaves(v, path + (i,))] or [path]
    return [path]


def _lists(node, path=()) -> list:
    out = [path] if isinstance(node, list) and node else []
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    return out + [p for k, v in children for p in _lists(v, path + (k,))]


def _get(node, path):
    for k in path:
        node = node[k]
    return node


def _set(node, path, value):
    _get(node, path[:-1])[path[-1]] = value


def apply_yaml(data, m: Mutation, names: list) -> tuple:
    """Apply the YAML operator ``m`` to ``data`` (parsed YAML, changed in
    place where it is a mapping); ``names`` are the strings a leaf may be set
    to besides :data:`YAML_JUNK`. Returns (data, label)."""
    if not isinstance(data, dict) or not data:
        return data, "(YAML no longer a mapping: mutation skipped)"
    keys = list(data)
    if m.op == "yaml_drop_key":
        key = keys[m.site % len(keys)]
        del data[key]
        return data, f"YAML key {key!r} removed"
    if m.op == "yaml_replace_value":
        key = keys[m.site % len(keys)]
        data[key] = YAML_JUNK[m.arg % len(YAML_JUNK)]
        return data, f"YAML {key!r} = {data[key]!r}"
    leaves = [p for p in _leaves(data) if p]
    if m.op == "yaml_set_leaf":
        path = leaves[m.site % len(leaves)]
        choices = list(names) + list(YAML_JUNK)
        value = choices[m.arg % len(choices)]
        _set(data, path, copy.deepcopy(value))
        return data, f"YAML {list(path)} = {value!r}"
    if m.op == "yaml_swap_leaves":
        p1, p2 = leaves[m.site % len(leaves)], leaves[m.arg % len(leaves)]
        v1, v2 = _get(data, p1), _get(data, p2)
        _set(data, p1, v2)
        _set(data, p2, v1)
        return data, f"YAML {list(p1)} <-> {list(p2)}"
    lists = _lists(data)
    if not lists:
        return data, "(YAML has no non-empty list: mutation skipped)"
    path = lists[m.site % len(lists)]
    seq = _get(data, path)
    i = m.arg % len(seq)
    if m.op == "yaml_duplicate_entry":
        seq.insert(i + 1, copy.deepcopy(seq[i]))
        return data, f"YAML {list(path)}[{i}] duplicated"
    if m.op == "yaml_drop_entry":
        del seq[i]
        return data, f"YAML {list(path)}[{i}] removed"
    raise ValueError(f"unknown mutation operator {m.op!r}")


# -- hypothesis strategies ----------------------------------------------------
def mutations(base: str) -> st.SearchStrategy:
    """One mutation of the files of ``base`` (YAML operators only when it has a side file)."""
    ops = URDF_OPS + (YAML_OPS if BASES[base][1] else ())
    index = st.integers(0, 2 ** 16)
    return st.builds(Mutation, st.sampled_from(ops), index, index)


def cases(max_mutations: int = 3) -> st.SearchStrategy:
    """A :class:`Case`: a built-in model and 1..``max_mutations`` mutations."""
    return st.sampled_from(sorted(BASES)).flatmap(
        lambda base: st.lists(mutations(base), min_size=1, max_size=max_mutations).map(
            lambda ms: Case(base, tuple(ms))))


def draw_cases(n: int, seed: int = 0, max_mutations: int = 3) -> list:
    """``n`` distinct cases drawn by hypothesis with a fixed ``seed``
    (reproducible; no example database)."""
    return draw_distinct(cases(max_mutations), n, seed)


def draw_distinct(strategy: st.SearchStrategy, n: int, seed: int = 0) -> list:
    """``n`` distinct (hashable) examples of ``strategy`` drawn by hypothesis
    with a fixed ``seed``, in the order drawn (reproducible; no example
    database)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as with_seed

    found: dict = {}
    for attempt in range(20):           # duplicates are drawn again, from the next seed
        need = n - len(found)
        if need <= 0:
            break

        @with_seed(1000 * seed + attempt)
        @settings(max_examples=need + need // 5 + 10, database=None, deadline=None,
                  phases=[Phase.generate], suppress_health_check=list(HealthCheck))
        @given(strategy)
        def collect(case):
            found.setdefault(case, None)
        collect()
    return list(found)[:n]

