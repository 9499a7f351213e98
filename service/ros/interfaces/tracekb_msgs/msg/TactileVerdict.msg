# A tactile detector's verdict on a segment, published on ~tactile/verdict once it is told.
# `verification` is the IRI of the verification action told for it, `action` the verified
# action ("" when none was named).  When the segment could not be judged, `message` is
# "<error type>: <text>" and nothing was told.
string detector
bool result
float64 score
string label
string model_version
string verification
string action
string message
# The segment: its first sample's Unix time and its samples per patch.
float64 start
uint32 samples
