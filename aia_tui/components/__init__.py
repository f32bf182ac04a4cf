"""The app's screens (start, teach, review, dialogs) and widgets (camera views, control
timeline, stage scoreboard, counters, round progress, help)."""
