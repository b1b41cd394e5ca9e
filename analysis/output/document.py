"""A small document model rendered both as Markdown and as one self-contained
HTML page (images embedded as data URIs, SVG inline)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

__all__ = ["Document"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:1em 0;font-size:0.92em}
th,td{border:1px solid #bbb;padding:4px 8px;text-align:right}
th{background:#eef2f7}td:nth-child(-n+2),th:nth-child(-n+2){text-align:left}
img,svg{max-width:100%;height:auto;border:1px solid #ddd;margin:0.5em 0}
.holds{color:#0a7d2c;font-weight:bold}.fails{color:#b3261e;font-weight:bold}
code{background:#f3f3f3;padding:0 3px}
"""


class Document:
    def __init__(self, title: str, base: Path):
        self.title = title
        self.base = Path(base)
        self.blocks: list[tuple] = []

    def heading(self, text: str, level: int = 2):
        self.blocks.append(("heading", text, level))

    def paragraph(self, text: str):
        self.blocks.append(("paragraph", text))

    def bullets(self, items):
        self.blocks.append(("bullets", list(items)))

    def table(self, header, rows):
        self.blocks.append(("table", list(header), [list(r) for r in rows]))

    def image(self, path, caption: str):
        self.blocks.append(("image", Path(path), caption))

    def verdict(self, key: str, claim: str, verdict: str, detail: str):
        self.blocks.append(("verdict", key, claim, verdict, detail))

    def links(self, items):
        """``(text, path)`` pairs, each path relative to the report's folder."""
        self.blocks.append(("links", [(text, Path(path).as_posix()) for text, path in items]))

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                out += ["#" * block[2] + " " + block[1], ""]
            elif kind == "paragraph":
                out += [block[1], ""]
            elif kind == "bullets":
                out += [f"- {item}" for item in block[1]] + [""]
            elif kind == "table":
                header, rows = block[1], block[2]
                out.append("| " + " | ".join(header) + " |")
                out.append("|" + "---|" * len(header))
                out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
                out.append("")
            elif kind == "image":
                rel = block[1].relative_to(self.base).as_posix()
                out += [f"![{block[2]}]({rel})", "", f"*{block[2]}*", ""]
            elif kind == "verdict":
                _, key, claim, verdict, detail = block
                out += [f"- **({key}) {claim}** — **{verdict}**. {detail}", ""]
            elif kind == "links":
                out += [f"- [{text}]({path})" for text, path in block[1]] + [""]
        return "\n".join(out)

    def html(self) -> str:
        esc = html.escape
        body = [f"<h1>{esc(self.title)}</h1>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                body.append(f"<h{block[2]}>{esc(block[1])}</h{block[2]}>")
            elif kind == "paragraph":
                body.append(f"<p>{esc(block[1])}</p>")
            elif kind == "bullets":
                body.append("<ul>" + "".join(f"<li>{esc(str(i))}</li>" for i in block[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{esc(str(h))}</th>" for h in block[1])
                rows = "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in row) + "</tr>"
                               for row in block[2])
                body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
            elif kind == "image":
                path, caption = block[1], block[2]
                if path.suffix == ".svg":
                    svg = path.read_text()
                    svg = svg[svg.find("<svg"):]
                    body.append(f"<figure>{svg}<figcaption>{esc(caption)}</figcaption></figure>")
                else:
                    data = base64.b64encode(path.read_bytes()).decode()
                    body.append(f'<figure><img alt="{esc(caption)}" src="data:image/png;base64,'
                                f'{data}"><figcaption>{esc(caption)}</figcaption></figure>')
            elif kind == "verdict":
                _, key, claim, verdict, detail = block
                body.append(f'<p><b>({esc(key)}) {esc(claim)}</b> — <span class="{esc(verdict)}">'
                            f"{esc(verdict)}</span>. {esc(detail)}</p>")
            elif kind == "links":
                body.append("<ul>" + "".join(f'<li><a href="{esc(path)}">{esc(text)}</a></li>'
                                             for text, path in block[1]) + "</ul>")
        return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(self.title)}</title>"
                f"<style>{_CSS}</style></head><body>{''.join(body)}</body></html>")
