# The tactile bridge's state (latched on ~tactile/state): "operating" while a segment records,
# else "free"; `since` the Unix time it began.
string state
float64 since
