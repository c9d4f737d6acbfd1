"""How the book's bibliography renders, registered as pybtex plugins.

- Formatting style ``fosp`` (``bibtex_default_style``): pybtex's ``plain``
  style, except that a LaTeX superscript in a field, such as the
  ``{PI}$^\\lambda${D}$^\\mu$`` of a title, renders as a superscript instead
  of as raw LaTeX (pybtex keeps math as text).
- Referencing style ``fosp_author_year`` (``bibtex_reference_style``):
  sphinxcontrib-bibtex's ``author_year``, except that a work without a year
  is cited by its authors alone, instead of with the invented year "n.d.";
  its entry's ``note`` says that the year is not stated.
"""

from __future__ import annotations

import codecs
import re
import unicodedata
from dataclasses import dataclass

import latexcodec  # noqa: F401  (registers the "ulatex" codec)
from pybtex.plugin import register_plugin
from pybtex.richtext import BaseMultipartText, String, Tag
from pybtex.style.formatting.plain import Style as PlainStyle
from pybtex.style.template import field, first_of, join, optional
from sphinxcontrib.bibtex.plugin import register_plugin as sphinxcontrib_register_plugin
from sphinxcontrib.bibtex.style.referencing.author_year import AuthorYearReferenceStyle
from sphinxcontrib.bibtex.style.referencing.basic_author_year import (
    BasicAuthorYearParentheticalReferenceStyle,
    BasicAuthorYearTextualReferenceStyle,
)
from sphinxcontrib.bibtex.style.referencing.extra_author import ExtraAuthorReferenceStyle
from sphinxcontrib.bibtex.style.referencing.extra_empty import ExtraEmptyReferenceStyle
from sphinxcontrib.bibtex.style.referencing.extra_label import ExtraLabelReferenceStyle
from sphinxcontrib.bibtex.style.referencing.extra_year import ExtraYearReferenceStyle
from sphinxcontrib.bibtex.style.template import join2, post_text, pre_text, reference

# $^x$, $^{x}$ or $^\lambda$ (latexcodec leaves a space after a command name)
_SUPERSCRIPT = re.compile(r"\$\^\{?\s*(\\[A-Za-z]+|[^{}$\s]+)\s*\}?\s*\$")


def _text(latex: str) -> str:
    # a Greek letter command by its Unicode name; anything else through latexcodec
    latex = latex.strip()
    if latex.startswith("\\"):
        name = latex[1:].upper().replace("LAMBDA", "LAMDA")   # Unicode's spelling
        try:
            return unicodedata.lookup(f"GREEK SMALL LETTER {name}")
        except KeyError:
            pass
    return codecs.decode(latex, "ulatex")


def _superscripts(node):
    if isinstance(node, String):
        out, pos = [], 0
        for m in _SUPERSCRIPT.finditer(node.value):
            out += [String(node.value[pos:m.start()]), Tag("sup", _text(m.group(1)))]
            pos = m.end()
        return [node] if not out else [*out, String(node.value[pos:])]
    if isinstance(node, BaseMultipartText):
        return [node._create_similar([p for c in node.parts for p in _superscripts(c)])]
    return [node]


class FospStyle(PlainStyle):
    """pybtex's plain style with LaTeX superscripts rendered."""

    def format_entry(self, label, entry, bib_data=None):
        formatted = super().format_entry(label, entry, bib_data=bib_data)
        formatted.text = _superscripts(formatted.text)[0]
        return formatted


@dataclass
class _Parenthetical(BasicAuthorYearParentheticalReferenceStyle):
    def inner(self, role_name):
        return join2(sep1=self.pre_text_sep, sep2=self.post_text_sep)[
            pre_text,
            reference[join(sep=self.author_year_sep)[
                self.person.author_or_editor_or_title(full="s" in role_name),
                optional[field("year")],
            ]],
            post_text,
        ]


@dataclass
class _Textual(BasicAuthorYearTextualReferenceStyle):
    def inner(self, role_name):
        author = self.person.author_or_editor_or_title(full="s" in role_name)
        return first_of[
            optional[join(sep=self.text_reference_sep)[
                author,
                join[
                    self.bracket.left,
                    join2(sep1=self.pre_text_sep, sep2=self.post_text_sep)[
                        pre_text, reference[field("year")], post_text,
                    ],
                    self.bracket.right,
                ],
            ]],
            reference[author],          # undated: the authors are the link
        ]


@dataclass
class FospAuthorYear(AuthorYearReferenceStyle):
    """sphinxcontrib-bibtex's author_year style; an undated work is cited without a year."""

    def __post_init__(self):
        self.styles.extend([
            _Parenthetical(bracket=self.bracket_parenthetical, person=self.person,
                           author_year_sep=self.author_year_sep,
                           pre_text_sep=self.pre_text_sep, post_text_sep=self.post_text_sep),
            _Textual(bracket=self.bracket_textual, person=self.person,
                     text_reference_sep=self.text_reference_sep,
                     pre_text_sep=self.pre_text_sep, post_text_sep=self.post_text_sep),
            ExtraAuthorReferenceStyle(bracket=self.bracket_author, person=self.person),
            ExtraLabelReferenceStyle(bracket=self.bracket_label),
            ExtraYearReferenceStyle(bracket=self.bracket_year),
            ExtraEmptyReferenceStyle(),
        ])
        # skip AuthorYearReferenceStyle.__post_init__, which would add its own styles
        super(AuthorYearReferenceStyle, self).__post_init__()


register_plugin("pybtex.style.formatting", "fosp", FospStyle)
sphinxcontrib_register_plugin("sphinxcontrib.bibtex.style.referencing", "fosp_author_year",
                              FospAuthorYear)


def setup(app):
    return {"parallel_read_safe": True, "parallel_write_safe": True}
