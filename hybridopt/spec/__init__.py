"""The problem file: YAML with lines, diagnostics, the expression language, inline models, sections."""
