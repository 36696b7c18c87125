"""Runs: settings, the one build path (plant, sensors, controller from settings), single and batch runs, their
summaries and plots.
"""
