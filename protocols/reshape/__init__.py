"""Loop reshaping: the ordered loop deforms to the chosen shape."""
