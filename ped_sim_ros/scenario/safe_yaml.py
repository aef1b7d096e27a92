"""YAML loading with bounded cost: nesting depth and alias expansion are budgeted.

A YAML document can describe far more data than it contains: an anchor referenced ten
times per level, twelve levels deep ("billion laughs"), is a 300-byte file whose
expansion has 10^12 nodes. PyYAML shares the objects of an alias, so loading is fast,
but anything that walks the data (validation, error messages, ``summary``) walks the
expansion. And a list nested 2,000 levels deep makes the recursive composer raise
RecursionError.

``BoundedComposer`` is a mixin for a PyYAML loader that, while it composes the node
graph (before anything is constructed),

* counts the nodes every alias stands for (the anchored node's expanded size, computed
  bottom-up once per node, so the count never expands anything) and raises
  ``YamlLimitError`` once the total exceeds ``limits.MAX_ALIAS_NODES``;
* refuses an alias to a node that is still being composed (a recursive structure);
* refuses nesting deeper than ``limits.MAX_YAML_DEPTH`` before Python's recursion limit
  is anywhere near;
* refuses more than ``limits.MAX_YAML_NODES`` nodes in one document (PyYAML handles
  10,000-50,000 nodes per second, so this bounds the time of a load to seconds);
* turns an integer too long for Python (> 4300 digits, a ValueError) into a message.
"""
from __future__ import annotations

import yaml
from yaml.events import (AliasEvent, MappingEndEvent, MappingStartEvent, SequenceEndEvent,
                         SequenceStartEvent)
from yaml.nodes import MappingNode, SequenceNode

from ped_sim_ros.scenario import limits


class YamlLimitError(yaml.YAMLError):
    """A document over one of the budgets. ``line`` (1-based) and ``message`` (the
    ``expected ..., got ...`` part)."""

    def __init__(self, line: int, message: str):
        self.line = line
        self.message = message
        super().__init__(f"line {line}: {message}")


class BoundedComposer:
    """Mixin (put it before the loader class): see the module docstring. The collection
    composers are PyYAML's (yaml/composer.py, 6.0) with the bookkeeping added."""

    max_alias_nodes = limits.MAX_ALIAS_NODES
    max_depth = limits.MAX_YAML_DEPTH
    max_nodes = limits.MAX_YAML_NODES

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if hasattr(cls, "add_constructor"):
            cls.add_constructor("tag:yaml.org,2002:int", _construct_int)

    def compose_document(self):
        self._sizes: dict[int, int] = {}    # id(node) -> expanded node count
        self._open: set[int] = set()       # ids of collections being composed
        self._alias_total = 0
        self._depth = 0
        self._nodes = 0
        try:
            return super().compose_document()
        finally:
            self._sizes, self._open = {}, set()

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, AliasEvent):
            node = self.anchors.get(event.anchor)
            if node is not None:  # (an undefined alias is PyYAML's error)
                line = event.start_mark.line + 1
                if id(node) in self._open:
                    raise YamlLimitError(line, f"expected an alias to a finished node, got "
                                         f"*{event.anchor} inside its own anchor (a "
                                         f"recursive structure)")
                self._alias_total += self._sizes.get(id(node), 1)
                if self._alias_total > self.max_alias_nodes:
                    raise YamlLimitError(line, f"expected at most {self.max_alias_nodes} "
                                         f"nodes expanded through aliases (*name), got more "
                                         f"at *{event.anchor} (an alias bomb?)")
            return super().compose_node(parent, index)
        if not isinstance(event, (SequenceStartEvent, MappingStartEvent)):
            return super().compose_node(parent, index)
        self._depth += 1
        try:
            if self._depth > self.max_depth:
                raise YamlLimitError(event.start_mark.line + 1,
                                     f"expected lists and mappings nested at most "
                                     f"{self.max_depth} levels deep, got deeper")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def _count(self, mark) -> None:
        self._nodes += 1
        if self._nodes > self.max_nodes:
            raise YamlLimitError(mark.line + 1, f"expected at most {self.max_nodes} YAML nodes "
                                 f"(values, lists, mappings) in a document, got more")

    def compose_scalar_node(self, anchor):
        node = super().compose_scalar_node(anchor)
        self._count(node.start_mark)
        self._sizes[id(node)] = 1
        return node

    def _start(self, cls, anchor):
        start_event = self.get_event()
        tag = start_event.tag
        if tag is None or tag == "!":
            tag = self.resolve(cls, None, start_event.implicit)
        node = cls(tag, [], start_event.start_mark, None, flow_style=start_event.flow_style)
        self._count(node.start_mark)
        if anchor is not None:
            self.anchors[anchor] = node
        self._open.add(id(node))
        return node

    def _end(self, node, size: int):
        node.end_mark = self.get_event().end_mark
        self._open.discard(id(node))
        self._sizes[id(node)] = size
        return node

    def compose_sequence_node(self, anchor):
        node = self._start(SequenceNode, anchor)
        size, index = 1, 0
        while not self.check_event(SequenceEndEvent):
            child = self.compose_node(node, index)
            node.value.append(child)
            size += self._sizes.get(id(child), 1)
            index += 1
        return self._end(node, size)

    def compose_mapping_node(self, anchor):
        node = self._start(MappingNode, anchor)
        size = 1
        while not self.check_event(MappingEndEvent):
            key = self.compose_node(node, None)
            value = self.compose_node(node, key)
            node.value.append((key, value))
            size += self._sizes.get(id(key), 1) + self._sizes.get(id(value), 1)
        return self._end(node, size)


def _construct_int(loader, node):
    """PyYAML's int constructor; Python refuses to convert more than 4300 digits
    (ValueError, CVE-2020-10735), which becomes a YamlLimitError with the line."""
    try:
        return yaml.SafeLoader.construct_yaml_int(loader, node)
    except ValueError:
        digits = sum(ch.isdigit() for ch in str(node.value))
        raise YamlLimitError(node.start_mark.line + 1, f"expected an integer of at most "
                             f"4300 digits, got one of {digits} digits") from None


def bounded_loader(base):
    """A loader class: ``BoundedComposer`` over ``base`` (a SafeLoader subclass)."""
    return type(f"Bounded{base.__name__}", (BoundedComposer, base), {})


def load(text: str, base=None):
    """``yaml.load`` with the budgets (base: yaml.SafeLoader by default)."""
    loader = bounded_loader(base or yaml.SafeLoader)
    return yaml.load(text, Loader=loader)  # noqa: S506 (a SafeLoader subclass)
