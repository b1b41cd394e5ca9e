"""Output: whole-or-absent files and strict JSON, figures (one lazy pyplot),
documents (Markdown and self-contained HTML), drawings of Diagrams and the
generated scenario reference."""

from hpm import public_api

__all__, __getattr__, __dir__ = public_api(__name__, {
    ".files": ["atomic_write_text", "atomic_write_bytes", "atomic_write_json", "atomic_path",
               "atomic_folder", "strict_json", "check_output_dir", "check_output_file",
               "locked_folder", "locked_target", "remove_partials", "json_ready"],
    ".plots": ["pyplot", "save_figure"],
    ".progress": ["progress_bar"],
    ".document": ["Document"],
    ".drawing": ["figure_dot", "figure_edges", "render_graphviz", "FORMATS"],
    ".reference": ["reference_markdown", "reference_rows"],
})
