"""The variants a robot description offers, read from its file without expanding it.

A xacro description declares them in its ``<redres>`` element as
``<variants names="3RRR PRRR+2RRR 2PRRR+RRR 3PRRR"/>``: the values its xacro argument
``variant`` takes; ``<xacro:arg name="variant" default="..."/>`` names the default.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from ..exceptions import DescriptionError
from ..formats import unknown_key_message


@dataclass(frozen=True)
class Variants:
    """The declared variants of a description.

    Attributes:
        names: Values of the xacro ``variant`` argument, as declared (empty: none declared).
        default: The argument's default, or None.
    """

    names: tuple[str, ...]
    default: str | None


def declared_variants(path: Path) -> Variants:
    """The variants that the description file ``path`` declares (none for a file that is not XML).

    Raises:
        DescriptionError: The file is not well-formed XML.
    """
    if path.suffix not in (".xacro", ".urdf"):
        return Variants((), None)
    try:
        root = etree.parse(str(path)).getroot()
    except (OSError, etree.XMLSyntaxError) as error:
        raise DescriptionError(f"not a readable XML description ({error})", file=str(path)) from None
    names: tuple[str, ...] = ()
    for element in root.iter("variants"):
        if element.getparent() is not None and element.getparent().tag == "redres":
            names = tuple(element.get("names", "").split())
            break
    default = None
    for element in root.iter(etree.Element):
        if etree.QName(element).localname == "arg" and element.get("name") == "variant":
            default = element.get("default")
            break
    return Variants(names, default)


def match_variant(path: Path, given: str | None) -> str | None:
    """The variant of ``path`` to expand: the declared name that ``given`` matches regardless
    of case, the default when ``given`` is None, ``given`` as it is when none are declared.

    Raises:
        DescriptionError: ``given`` names no declared variant (the message lists them), or
            the file is a plain URDF, which has none.
    """
    variants = declared_variants(path)
    if given is None:
        return variants.default
    if not variants.names:
        if path.suffix != ".xacro":
            raise DescriptionError(f"a variant was asked ({given!r}) but this description has none", file=str(path))
        return given
    for name in variants.names:
        if name.casefold() == given.casefold():
            return name
    raise DescriptionError(f"unknown variant {given!r}; valid: {', '.join(variants.names)}", file=str(path))


def check_arguments(path: Path, given: Iterable[str]) -> None:
    """Refuse xacro arguments that the description ``path`` neither declares (``<xacro:arg name=...>``)
    nor reads (``$(arg name)``), naming the nearest one; a description that includes other files is
    not checked (their arguments count too).

    Raises:
        DescriptionError: An argument is not declared.
    """
    given = list(given)
    if not given or path.suffix != ".xacro":
        return
    root = etree.parse(str(path)).getroot()
    names, includes = set(), False
    for element in root.iter(etree.Element):
        localname = etree.QName(element).localname
        if localname == "arg" and element.get("name"):
            names.add(element.get("name"))
        includes = includes or localname == "include"
    names.update(re.findall(r"\$\(arg\s+([^\s)]+)\)", path.read_text(errors="replace")))
    for name in given:
        if name not in names and not includes:
            raise DescriptionError(unknown_key_message(name, sorted(names), kind="xacro argument"), file=str(path))

