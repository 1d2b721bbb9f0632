"""The live web view (issue 13): a role that serves one read-only page showing the running
pipeline (fisheye with the windows, the chosen window, the fused channels, the attention heatmap,
a top-down map, the reward terms and the status table) over a WebSocket. docs/record.md."""
