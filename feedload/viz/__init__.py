"""Pictures and the HTML report, drawn from a sweep directory."""
