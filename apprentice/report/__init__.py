"""Reports: document blocks and their HTML/Markdown renderings, figures, the evaluation report."""
