"""Research code: fitting the model to captures, evaluating it against them, the paper's figures.

Not on any user command's hot path; imported only by ``stepcli fit``, ``stepcli evaluate``,
``stepcli db stats --plot`` and the tools that regenerate docs/.
"""
