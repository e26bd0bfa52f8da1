"""cam — from parts to laser jobs: profiles, perforation, kerf, nesting, cut order, G-code."""
