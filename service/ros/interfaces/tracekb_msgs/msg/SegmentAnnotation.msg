# A segment annotation, as the Tactipatch UI makes them: "operating" starts a segment, "free"
# ends it (then the detector judges it), "success" or "failure" is the annotated outcome of
# the segment just ended (and ends one still running).  `stamp` is the Unix time it holds from
# (0: when it arrives): a segment ends once the samples up to its end have come (ROS orders no
# messages across topics), or a second later.  `action` is the IRI of the verified NEEM action
# (optional; full or prefix:local), `participants` what was verified, `note` more words (e.g. a
# needle failure mode).
float64 stamp
string label
string action
string[] participants
string note
