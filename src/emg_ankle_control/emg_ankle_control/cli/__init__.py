"""Command-line tools: predict, fit, evaluate, bag tools, closed-loop run."""
