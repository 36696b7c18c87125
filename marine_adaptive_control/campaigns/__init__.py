"""Campaigns and tuning: Monte-Carlo run spaces, their draws, summaries and the shipping checks."""
