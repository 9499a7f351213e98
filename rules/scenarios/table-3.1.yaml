# Every verified step of D4.2 Table 3.1, each three times: the action with its verification
# action (linked with isVerifiedBy and told closed: this is its verification), then the
# verifier's result. Passed -> is_successful true, failed -> false, nothing reported -> unknown.
# Run it: .venv/bin/tracekb check rules/scenarios/table-3.1.yaml
name: Verified steps of D4.2 Table 3.1
ontologies: [../../ontology/tracebot-process.ttl]
rules: [../tracebot-process.swrl]
steps:
  - name: "2.1 OpenPack (foil removed): the action and its verification"
    tell: "[has_type(tracebot:t31_OpenPack_true, tracebot:'OpenPack'), has_type(tracebot:t31_OpenPack_true_check, tracebot:'VerifyFoilRemoved'), triple(tracebot:t31_OpenPack_true, tracebot:isVerifiedBy, tracebot:t31_OpenPack_true_check), closed(triple(tracebot:t31_OpenPack_true, tracebot:isVerifiedBy, _))]"
  - name: "2.1 OpenPack: the verification passed"
    tell: "triple(tracebot:t31_OpenPack_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "2.1 OpenPack, verification passed"
    ask: "is_successful(tracebot:t31_OpenPack_true)"
    expect: true
    rules: ['Success:OpenPack']
  - name: "2.1 OpenPack (foil removed): the action and its verification"
    tell: "[has_type(tracebot:t31_OpenPack_false, tracebot:'OpenPack'), has_type(tracebot:t31_OpenPack_false_check, tracebot:'VerifyFoilRemoved'), triple(tracebot:t31_OpenPack_false, tracebot:isVerifiedBy, tracebot:t31_OpenPack_false_check), closed(triple(tracebot:t31_OpenPack_false, tracebot:isVerifiedBy, _))]"
  - name: "2.1 OpenPack: the verification failed"
    tell: "triple(tracebot:t31_OpenPack_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "2.1 OpenPack, verification failed"
    ask: "is_successful(tracebot:t31_OpenPack_false)"
    expect: false
    rules: ['Success:OpenPack']
  - name: "2.1 OpenPack (foil removed): the action and its verification"
    tell: "[has_type(tracebot:t31_OpenPack_unknown, tracebot:'OpenPack'), has_type(tracebot:t31_OpenPack_unknown_check, tracebot:'VerifyFoilRemoved'), triple(tracebot:t31_OpenPack_unknown, tracebot:isVerifiedBy, tracebot:t31_OpenPack_unknown_check), closed(triple(tracebot:t31_OpenPack_unknown, tracebot:isVerifiedBy, _))]"
  - name: "2.1 OpenPack, verification not reported"
    ask: "is_successful(tracebot:t31_OpenPack_unknown)"
    expect: unknown
    rules: ['Success:OpenPack']
  - name: "2.2 RemoveKit (all parts present): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveKit_true, tracebot:'RemoveKit'), has_type(tracebot:t31_RemoveKit_true_check, tracebot:'VerifyAllPartsPresent'), triple(tracebot:t31_RemoveKit_true, tracebot:isVerifiedBy, tracebot:t31_RemoveKit_true_check), closed(triple(tracebot:t31_RemoveKit_true, tracebot:isVerifiedBy, _))]"
  - name: "2.2 RemoveKit: the verification passed"
    tell: "triple(tracebot:t31_RemoveKit_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "2.2 RemoveKit, verification passed"
    ask: "is_successful(tracebot:t31_RemoveKit_true)"
    expect: true
    rules: ['Success:RemoveKit']
  - name: "2.2 RemoveKit (all parts present): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveKit_false, tracebot:'RemoveKit'), has_type(tracebot:t31_RemoveKit_false_check, tracebot:'VerifyAllPartsPresent'), triple(tracebot:t31_RemoveKit_false, tracebot:isVerifiedBy, tracebot:t31_RemoveKit_false_check), closed(triple(tracebot:t31_RemoveKit_false, tracebot:isVerifiedBy, _))]"
  - name: "2.2 RemoveKit: the verification failed"
    tell: "triple(tracebot:t31_RemoveKit_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "2.2 RemoveKit, verification failed"
    ask: "is_successful(tracebot:t31_RemoveKit_false)"
    expect: false
    rules: ['Success:RemoveKit']
  - name: "2.2 RemoveKit (all parts present): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveKit_unknown, tracebot:'RemoveKit'), has_type(tracebot:t31_RemoveKit_unknown_check, tracebot:'VerifyAllPartsPresent'), triple(tracebot:t31_RemoveKit_unknown, tracebot:isVerifiedBy, tracebot:t31_RemoveKit_unknown_check), closed(triple(tracebot:t31_RemoveKit_unknown, tracebot:isVerifiedBy, _))]"
  - name: "2.2 RemoveKit, verification not reported"
    ask: "is_successful(tracebot:t31_RemoveKit_unknown)"
    expect: unknown
    rules: ['Success:RemoveKit']
  - name: "3.2 InsertTubeIntoPump (pull at tube): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertTubeIntoPump_true, tracebot:'InsertTubeIntoPump'), has_type(tracebot:t31_InsertTubeIntoPump_true_check, tracebot:'PullTube'), triple(tracebot:t31_InsertTubeIntoPump_true, tracebot:isVerifiedBy, tracebot:t31_InsertTubeIntoPump_true_check), closed(triple(tracebot:t31_InsertTubeIntoPump_true, tracebot:isVerifiedBy, _))]"
  - name: "3.2 InsertTubeIntoPump: the verification passed"
    tell: "triple(tracebot:t31_InsertTubeIntoPump_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "3.2 InsertTubeIntoPump, verification passed"
    ask: "is_successful(tracebot:t31_InsertTubeIntoPump_true)"
    expect: true
    rules: ['Success:InsertTubeIntoPump']
  - name: "3.2 InsertTubeIntoPump (pull at tube): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertTubeIntoPump_false, tracebot:'InsertTubeIntoPump'), has_type(tracebot:t31_InsertTubeIntoPump_false_check, tracebot:'PullTube'), triple(tracebot:t31_InsertTubeIntoPump_false, tracebot:isVerifiedBy, tracebot:t31_InsertTubeIntoPump_false_check), closed(triple(tracebot:t31_InsertTubeIntoPump_false, tracebot:isVerifiedBy, _))]"
  - name: "3.2 InsertTubeIntoPump: the verification failed"
    tell: "triple(tracebot:t31_InsertTubeIntoPump_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "3.2 InsertTubeIntoPump, verification failed"
    ask: "is_successful(tracebot:t31_InsertTubeIntoPump_false)"
    expect: false
    rules: ['Success:InsertTubeIntoPump']
  - name: "3.2 InsertTubeIntoPump (pull at tube): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertTubeIntoPump_unknown, tracebot:'InsertTubeIntoPump'), has_type(tracebot:t31_InsertTubeIntoPump_unknown_check, tracebot:'PullTube'), triple(tracebot:t31_InsertTubeIntoPump_unknown, tracebot:isVerifiedBy, tracebot:t31_InsertTubeIntoPump_unknown_check), closed(triple(tracebot:t31_InsertTubeIntoPump_unknown, tracebot:isVerifiedBy, _))]"
  - name: "3.2 InsertTubeIntoPump, verification not reported"
    ask: "is_successful(tracebot:t31_InsertTubeIntoPump_unknown)"
    expect: unknown
    rules: ['Success:InsertTubeIntoPump']
  - name: "4.1 RemoveNeedleCap (can see needle): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveNeedleCap_true, tracebot:'RemoveNeedleCap'), has_type(tracebot:t31_RemoveNeedleCap_true_check, tracebot:'VerifyNeedleVisible'), triple(tracebot:t31_RemoveNeedleCap_true, tracebot:isVerifiedBy, tracebot:t31_RemoveNeedleCap_true_check), closed(triple(tracebot:t31_RemoveNeedleCap_true, tracebot:isVerifiedBy, _))]"
  - name: "4.1 RemoveNeedleCap: the verification passed"
    tell: "triple(tracebot:t31_RemoveNeedleCap_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "4.1 RemoveNeedleCap, verification passed"
    ask: "is_successful(tracebot:t31_RemoveNeedleCap_true)"
    expect: true
    rules: ['Success:RemoveNeedleCap']
  - name: "4.1 RemoveNeedleCap (can see needle): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveNeedleCap_false, tracebot:'RemoveNeedleCap'), has_type(tracebot:t31_RemoveNeedleCap_false_check, tracebot:'VerifyNeedleVisible'), triple(tracebot:t31_RemoveNeedleCap_false, tracebot:isVerifiedBy, tracebot:t31_RemoveNeedleCap_false_check), closed(triple(tracebot:t31_RemoveNeedleCap_false, tracebot:isVerifiedBy, _))]"
  - name: "4.1 RemoveNeedleCap: the verification failed"
    tell: "triple(tracebot:t31_RemoveNeedleCap_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "4.1 RemoveNeedleCap, verification failed"
    ask: "is_successful(tracebot:t31_RemoveNeedleCap_false)"
    expect: false
    rules: ['Success:RemoveNeedleCap']
  - name: "4.1 RemoveNeedleCap (can see needle): the action and its verification"
    tell: "[has_type(tracebot:t31_RemoveNeedleCap_unknown, tracebot:'RemoveNeedleCap'), has_type(tracebot:t31_RemoveNeedleCap_unknown_check, tracebot:'VerifyNeedleVisible'), triple(tracebot:t31_RemoveNeedleCap_unknown, tracebot:isVerifiedBy, tracebot:t31_RemoveNeedleCap_unknown_check), closed(triple(tracebot:t31_RemoveNeedleCap_unknown, tracebot:isVerifiedBy, _))]"
  - name: "4.1 RemoveNeedleCap, verification not reported"
    ask: "is_successful(tracebot:t31_RemoveNeedleCap_unknown)"
    expect: unknown
    rules: ['Success:RemoveNeedleCap']
  - name: "4.2 InsertNeedleIntoBottle (check force profile): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertNeedleIntoBottle_true, tracebot:'InsertNeedleIntoBottle'), has_type(tracebot:t31_InsertNeedleIntoBottle_true_check, tracebot:'VerifyNeedleForceProfile'), triple(tracebot:t31_InsertNeedleIntoBottle_true, tracebot:isVerifiedBy, tracebot:t31_InsertNeedleIntoBottle_true_check), closed(triple(tracebot:t31_InsertNeedleIntoBottle_true, tracebot:isVerifiedBy, _))]"
  - name: "4.2 InsertNeedleIntoBottle: the verification passed"
    tell: "triple(tracebot:t31_InsertNeedleIntoBottle_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "4.2 InsertNeedleIntoBottle, verification passed"
    ask: "is_successful(tracebot:t31_InsertNeedleIntoBottle_true)"
    expect: true
    rules: ['Success:InsertNeedleIntoBottle']
  - name: "4.2 InsertNeedleIntoBottle (check force profile): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertNeedleIntoBottle_false, tracebot:'InsertNeedleIntoBottle'), has_type(tracebot:t31_InsertNeedleIntoBottle_false_check, tracebot:'VerifyNeedleForceProfile'), triple(tracebot:t31_InsertNeedleIntoBottle_false, tracebot:isVerifiedBy, tracebot:t31_InsertNeedleIntoBottle_false_check), closed(triple(tracebot:t31_InsertNeedleIntoBottle_false, tracebot:isVerifiedBy, _))]"
  - name: "4.2 InsertNeedleIntoBottle: the verification failed"
    tell: "triple(tracebot:t31_InsertNeedleIntoBottle_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "4.2 InsertNeedleIntoBottle, verification failed"
    ask: "is_successful(tracebot:t31_InsertNeedleIntoBottle_false)"
    expect: false
    rules: ['Success:InsertNeedleIntoBottle']
  - name: "4.2 InsertNeedleIntoBottle (check force profile): the action and its verification"
    tell: "[has_type(tracebot:t31_InsertNeedleIntoBottle_unknown, tracebot:'InsertNeedleIntoBottle'), has_type(tracebot:t31_InsertNeedleIntoBottle_unknown_check, tracebot:'VerifyNeedleForceProfile'), triple(tracebot:t31_InsertNeedleIntoBottle_unknown, tracebot:isVerifiedBy, tracebot:t31_InsertNeedleIntoBottle_unknown_check), closed(triple(tracebot:t31_InsertNeedleIntoBottle_unknown, tracebot:isVerifiedBy, _))]"
  - name: "4.2 InsertNeedleIntoBottle, verification not reported"
    ask: "is_successful(tracebot:t31_InsertNeedleIntoBottle_unknown)"
    expect: unknown
    rules: ['Success:InsertNeedleIntoBottle']
  - name: "5 Wet (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wet_true, tracebot:'Wet'), has_type(tracebot:t31_Wet_true_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wet_true, tracebot:isVerifiedBy, tracebot:t31_Wet_true_check), closed(triple(tracebot:t31_Wet_true, tracebot:isVerifiedBy, _))]"
  - name: "5 Wet: the verification passed"
    tell: "triple(tracebot:t31_Wet_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "5 Wet, verification passed"
    ask: "is_successful(tracebot:t31_Wet_true)"
    expect: true
    rules: ['Success:Wet']
  - name: "5 Wet (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wet_false, tracebot:'Wet'), has_type(tracebot:t31_Wet_false_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wet_false, tracebot:isVerifiedBy, tracebot:t31_Wet_false_check), closed(triple(tracebot:t31_Wet_false, tracebot:isVerifiedBy, _))]"
  - name: "5 Wet: the verification failed"
    tell: "triple(tracebot:t31_Wet_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "5 Wet, verification failed"
    ask: "is_successful(tracebot:t31_Wet_false)"
    expect: false
    rules: ['Success:Wet']
  - name: "5 Wet (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wet_unknown, tracebot:'Wet'), has_type(tracebot:t31_Wet_unknown_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wet_unknown, tracebot:isVerifiedBy, tracebot:t31_Wet_unknown_check), closed(triple(tracebot:t31_Wet_unknown, tracebot:isVerifiedBy, _))]"
  - name: "5 Wet, verification not reported"
    ask: "is_successful(tracebot:t31_Wet_unknown)"
    expect: unknown
    rules: ['Success:Wet']
  - name: "6 TransferSample (confirm break and emptiness): the action and its verification"
    tell: "[has_type(tracebot:t31_TransferSample_true, tracebot:'TransferSample'), has_type(tracebot:t31_TransferSample_true_check, tracebot:'VerifyVialBrokenAndEmpty'), triple(tracebot:t31_TransferSample_true, tracebot:isVerifiedBy, tracebot:t31_TransferSample_true_check), closed(triple(tracebot:t31_TransferSample_true, tracebot:isVerifiedBy, _))]"
  - name: "6 TransferSample: the verification passed"
    tell: "triple(tracebot:t31_TransferSample_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "6 TransferSample, verification passed"
    ask: "is_successful(tracebot:t31_TransferSample_true)"
    expect: true
    rules: ['Success:TransferSample']
  - name: "6 TransferSample (confirm break and emptiness): the action and its verification"
    tell: "[has_type(tracebot:t31_TransferSample_false, tracebot:'TransferSample'), has_type(tracebot:t31_TransferSample_false_check, tracebot:'VerifyVialBrokenAndEmpty'), triple(tracebot:t31_TransferSample_false, tracebot:isVerifiedBy, tracebot:t31_TransferSample_false_check), closed(triple(tracebot:t31_TransferSample_false, tracebot:isVerifiedBy, _))]"
  - name: "6 TransferSample: the verification failed"
    tell: "triple(tracebot:t31_TransferSample_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "6 TransferSample, verification failed"
    ask: "is_successful(tracebot:t31_TransferSample_false)"
    expect: false
    rules: ['Success:TransferSample']
  - name: "6 TransferSample (confirm break and emptiness): the action and its verification"
    tell: "[has_type(tracebot:t31_TransferSample_unknown, tracebot:'TransferSample'), has_type(tracebot:t31_TransferSample_unknown_check, tracebot:'VerifyVialBrokenAndEmpty'), triple(tracebot:t31_TransferSample_unknown, tracebot:isVerifiedBy, tracebot:t31_TransferSample_unknown_check), closed(triple(tracebot:t31_TransferSample_unknown, tracebot:isVerifiedBy, _))]"
  - name: "6 TransferSample, verification not reported"
    ask: "is_successful(tracebot:t31_TransferSample_unknown)"
    expect: unknown
    rules: ['Success:TransferSample']
  - name: "7 FilterSample (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FilterSample_true, tracebot:'FilterSample'), has_type(tracebot:t31_FilterSample_true_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FilterSample_true, tracebot:isVerifiedBy, tracebot:t31_FilterSample_true_check), closed(triple(tracebot:t31_FilterSample_true, tracebot:isVerifiedBy, _))]"
  - name: "7 FilterSample: the verification passed"
    tell: "triple(tracebot:t31_FilterSample_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "7 FilterSample, verification passed"
    ask: "is_successful(tracebot:t31_FilterSample_true)"
    expect: true
    rules: ['Success:FilterSample']
  - name: "7 FilterSample (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FilterSample_false, tracebot:'FilterSample'), has_type(tracebot:t31_FilterSample_false_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FilterSample_false, tracebot:isVerifiedBy, tracebot:t31_FilterSample_false_check), closed(triple(tracebot:t31_FilterSample_false, tracebot:isVerifiedBy, _))]"
  - name: "7 FilterSample: the verification failed"
    tell: "triple(tracebot:t31_FilterSample_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "7 FilterSample, verification failed"
    ask: "is_successful(tracebot:t31_FilterSample_false)"
    expect: false
    rules: ['Success:FilterSample']
  - name: "7 FilterSample (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FilterSample_unknown, tracebot:'FilterSample'), has_type(tracebot:t31_FilterSample_unknown_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FilterSample_unknown, tracebot:isVerifiedBy, tracebot:t31_FilterSample_unknown_check), closed(triple(tracebot:t31_FilterSample_unknown, tracebot:isVerifiedBy, _))]"
  - name: "7 FilterSample, verification not reported"
    ask: "is_successful(tracebot:t31_FilterSample_unknown)"
    expect: unknown
    rules: ['Success:FilterSample']
  - name: "8 Wash (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wash_true, tracebot:'Wash'), has_type(tracebot:t31_Wash_true_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wash_true, tracebot:isVerifiedBy, tracebot:t31_Wash_true_check), closed(triple(tracebot:t31_Wash_true, tracebot:isVerifiedBy, _))]"
  - name: "8 Wash: the verification passed"
    tell: "triple(tracebot:t31_Wash_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "8 Wash, verification passed"
    ask: "is_successful(tracebot:t31_Wash_true)"
    expect: true
    rules: ['Success:Wash']
  - name: "8 Wash (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wash_false, tracebot:'Wash'), has_type(tracebot:t31_Wash_false_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wash_false, tracebot:isVerifiedBy, tracebot:t31_Wash_false_check), closed(triple(tracebot:t31_Wash_false, tracebot:isVerifiedBy, _))]"
  - name: "8 Wash: the verification failed"
    tell: "triple(tracebot:t31_Wash_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "8 Wash, verification failed"
    ask: "is_successful(tracebot:t31_Wash_false)"
    expect: false
    rules: ['Success:Wash']
  - name: "8 Wash (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_Wash_unknown, tracebot:'Wash'), has_type(tracebot:t31_Wash_unknown_check, tracebot:'ReadPumpData'), triple(tracebot:t31_Wash_unknown, tracebot:isVerifiedBy, tracebot:t31_Wash_unknown_check), closed(triple(tracebot:t31_Wash_unknown, tracebot:isVerifiedBy, _))]"
  - name: "8 Wash, verification not reported"
    ask: "is_successful(tracebot:t31_Wash_unknown)"
    expect: unknown
    rules: ['Success:Wash']
  - name: "9 FillMedia (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FillMedia_true, tracebot:'FillMedia'), has_type(tracebot:t31_FillMedia_true_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FillMedia_true, tracebot:isVerifiedBy, tracebot:t31_FillMedia_true_check), closed(triple(tracebot:t31_FillMedia_true, tracebot:isVerifiedBy, _))]"
  - name: "9 FillMedia: the verification passed"
    tell: "triple(tracebot:t31_FillMedia_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "9 FillMedia, verification passed"
    ask: "is_successful(tracebot:t31_FillMedia_true)"
    expect: true
    rules: ['Success:FillMedia']
  - name: "9 FillMedia (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FillMedia_false, tracebot:'FillMedia'), has_type(tracebot:t31_FillMedia_false_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FillMedia_false, tracebot:isVerifiedBy, tracebot:t31_FillMedia_false_check), closed(triple(tracebot:t31_FillMedia_false, tracebot:isVerifiedBy, _))]"
  - name: "9 FillMedia: the verification failed"
    tell: "triple(tracebot:t31_FillMedia_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "9 FillMedia, verification failed"
    ask: "is_successful(tracebot:t31_FillMedia_false)"
    expect: false
    rules: ['Success:FillMedia']
  - name: "9 FillMedia (read pump data): the action and its verification"
    tell: "[has_type(tracebot:t31_FillMedia_unknown, tracebot:'FillMedia'), has_type(tracebot:t31_FillMedia_unknown_check, tracebot:'ReadPumpData'), triple(tracebot:t31_FillMedia_unknown, tracebot:isVerifiedBy, tracebot:t31_FillMedia_unknown_check), closed(triple(tracebot:t31_FillMedia_unknown, tracebot:isVerifiedBy, _))]"
  - name: "9 FillMedia, verification not reported"
    ask: "is_successful(tracebot:t31_FillMedia_unknown)"
    expect: unknown
    rules: ['Success:FillMedia']
  - name: "10 CutTube (can see cut tube): the action and its verification"
    tell: "[has_type(tracebot:t31_CutTube_true, tracebot:'CutTube'), has_type(tracebot:t31_CutTube_true_check, tracebot:'VerifyTubeCut'), triple(tracebot:t31_CutTube_true, tracebot:isVerifiedBy, tracebot:t31_CutTube_true_check), closed(triple(tracebot:t31_CutTube_true, tracebot:isVerifiedBy, _))]"
  - name: "10 CutTube: the verification passed"
    tell: "triple(tracebot:t31_CutTube_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "10 CutTube, verification passed"
    ask: "is_successful(tracebot:t31_CutTube_true)"
    expect: true
    rules: ['Success:CutTube']
  - name: "10 CutTube (can see cut tube): the action and its verification"
    tell: "[has_type(tracebot:t31_CutTube_false, tracebot:'CutTube'), has_type(tracebot:t31_CutTube_false_check, tracebot:'VerifyTubeCut'), triple(tracebot:t31_CutTube_false, tracebot:isVerifiedBy, tracebot:t31_CutTube_false_check), closed(triple(tracebot:t31_CutTube_false, tracebot:isVerifiedBy, _))]"
  - name: "10 CutTube: the verification failed"
    tell: "triple(tracebot:t31_CutTube_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "10 CutTube, verification failed"
    ask: "is_successful(tracebot:t31_CutTube_false)"
    expect: false
    rules: ['Success:CutTube']
  - name: "10 CutTube (can see cut tube): the action and its verification"
    tell: "[has_type(tracebot:t31_CutTube_unknown, tracebot:'CutTube'), has_type(tracebot:t31_CutTube_unknown_check, tracebot:'VerifyTubeCut'), triple(tracebot:t31_CutTube_unknown, tracebot:isVerifiedBy, tracebot:t31_CutTube_unknown_check), closed(triple(tracebot:t31_CutTube_unknown, tracebot:isVerifiedBy, _))]"
  - name: "10 CutTube, verification not reported"
    ask: "is_successful(tracebot:t31_CutTube_unknown)"
    expect: unknown
    rules: ['Success:CutTube']
  - name: "11 Finish (in storage location): the action and its verification"
    tell: "[has_type(tracebot:t31_Finish_true, tracebot:'Finish'), has_type(tracebot:t31_Finish_true_check, tracebot:'VerifyInStorage'), triple(tracebot:t31_Finish_true, tracebot:isVerifiedBy, tracebot:t31_Finish_true_check), closed(triple(tracebot:t31_Finish_true, tracebot:isVerifiedBy, _))]"
  - name: "11 Finish: the verification passed"
    tell: "triple(tracebot:t31_Finish_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "11 Finish, verification passed"
    ask: "is_successful(tracebot:t31_Finish_true)"
    expect: true
    rules: ['Success:Finish']
  - name: "11 Finish (in storage location): the action and its verification"
    tell: "[has_type(tracebot:t31_Finish_false, tracebot:'Finish'), has_type(tracebot:t31_Finish_false_check, tracebot:'VerifyInStorage'), triple(tracebot:t31_Finish_false, tracebot:isVerifiedBy, tracebot:t31_Finish_false_check), closed(triple(tracebot:t31_Finish_false, tracebot:isVerifiedBy, _))]"
  - name: "11 Finish: the verification failed"
    tell: "triple(tracebot:t31_Finish_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "11 Finish, verification failed"
    ask: "is_successful(tracebot:t31_Finish_false)"
    expect: false
    rules: ['Success:Finish']
  - name: "11 Finish (in storage location): the action and its verification"
    tell: "[has_type(tracebot:t31_Finish_unknown, tracebot:'Finish'), has_type(tracebot:t31_Finish_unknown_check, tracebot:'VerifyInStorage'), triple(tracebot:t31_Finish_unknown, tracebot:isVerifiedBy, tracebot:t31_Finish_unknown_check), closed(triple(tracebot:t31_Finish_unknown, tracebot:isVerifiedBy, _))]"
  - name: "11 Finish, verification not reported"
    ask: "is_successful(tracebot:t31_Finish_unknown)"
    expect: unknown
    rules: ['Success:Finish']
  - name: "10 CloseClamp (detect clamp closure, score 0.93): the action and its verification"
    tell: "[has_type(tracebot:t31_CloseClamp_true_093, tracebot:'CloseClamp'), has_type(tracebot:t31_CloseClamp_true_093_check, tracebot:'DetectClampClosure'), triple(tracebot:t31_CloseClamp_true_093, tracebot:isVerifiedBy, tracebot:t31_CloseClamp_true_093_check), closed(triple(tracebot:t31_CloseClamp_true_093, tracebot:isVerifiedBy, _)), triple(tracebot:t31_CloseClamp_true_093_check, tracebot:hasVerificationScore, 0.93), closed(triple(tracebot:t31_CloseClamp_true_093_check, tracebot:hasVerificationScore, _))]"
  - name: "10 CloseClamp: the verification passed"
    tell: "triple(tracebot:t31_CloseClamp_true_093_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "10 CloseClamp, detector passed at score 0.93"
    ask: "is_successful(tracebot:t31_CloseClamp_true_093)"
    expect: true
    rules: ['Success:CloseClamp']
  - name: "10 CloseClamp (detect clamp closure, score 0.55): the action and its verification"
    tell: "[has_type(tracebot:t31_CloseClamp_true_055, tracebot:'CloseClamp'), has_type(tracebot:t31_CloseClamp_true_055_check, tracebot:'DetectClampClosure'), triple(tracebot:t31_CloseClamp_true_055, tracebot:isVerifiedBy, tracebot:t31_CloseClamp_true_055_check), closed(triple(tracebot:t31_CloseClamp_true_055, tracebot:isVerifiedBy, _)), triple(tracebot:t31_CloseClamp_true_055_check, tracebot:hasVerificationScore, 0.55), closed(triple(tracebot:t31_CloseClamp_true_055_check, tracebot:hasVerificationScore, _))]"
  - name: "10 CloseClamp: the verification passed"
    tell: "triple(tracebot:t31_CloseClamp_true_055_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "10 CloseClamp, detector passed at score 0.55 (below 0.8)"
    ask: "is_successful(tracebot:t31_CloseClamp_true_055)"
    expect: false
    rules: ['Success:CloseClamp']
  - name: "10 CloseClamp (detect clamp closure, score 0.93): the action and its verification"
    tell: "[has_type(tracebot:t31_CloseClamp_false_093, tracebot:'CloseClamp'), has_type(tracebot:t31_CloseClamp_false_093_check, tracebot:'DetectClampClosure'), triple(tracebot:t31_CloseClamp_false_093, tracebot:isVerifiedBy, tracebot:t31_CloseClamp_false_093_check), closed(triple(tracebot:t31_CloseClamp_false_093, tracebot:isVerifiedBy, _)), triple(tracebot:t31_CloseClamp_false_093_check, tracebot:hasVerificationScore, 0.93), closed(triple(tracebot:t31_CloseClamp_false_093_check, tracebot:hasVerificationScore, _))]"
  - name: "10 CloseClamp: the verification failed"
    tell: "triple(tracebot:t31_CloseClamp_false_093_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "10 CloseClamp, detector failed at score 0.93"
    ask: "is_successful(tracebot:t31_CloseClamp_false_093)"
    expect: false
    rules: ['Success:CloseClamp']
  - name: "10 CloseClamp (detect clamp closure, score 0.93): the action and its verification"
    tell: "[has_type(tracebot:t31_CloseClamp_unknown_093, tracebot:'CloseClamp'), has_type(tracebot:t31_CloseClamp_unknown_093_check, tracebot:'DetectClampClosure'), triple(tracebot:t31_CloseClamp_unknown_093, tracebot:isVerifiedBy, tracebot:t31_CloseClamp_unknown_093_check), closed(triple(tracebot:t31_CloseClamp_unknown_093, tracebot:isVerifiedBy, _)), triple(tracebot:t31_CloseClamp_unknown_093_check, tracebot:hasVerificationScore, 0.93), closed(triple(tracebot:t31_CloseClamp_unknown_093_check, tracebot:hasVerificationScore, _))]"
  - name: "10 CloseClamp, detector not reported at score 0.93"
    ask: "is_successful(tracebot:t31_CloseClamp_unknown_093)"
    expect: unknown
    rules: ['Success:CloseClamp']
  - name: "10 CutAndClose, clamp step passed: the action and its two steps"
    tell: "[has_type(tracebot:t31_CutAndClose_true, tracebot:'CutAndClose'), has_type(tracebot:t31_CutAndClose_true_cut, tracebot:'CutTube'), has_type(tracebot:t31_CutAndClose_true_clamp, tracebot:'CloseClamp'), triple(tracebot:t31_CutAndClose_true, tracebot:hasCuttingStep, tracebot:t31_CutAndClose_true_cut), closed(triple(tracebot:t31_CutAndClose_true, tracebot:hasCuttingStep, _)), triple(tracebot:t31_CutAndClose_true, tracebot:hasClampClosingStep, tracebot:t31_CutAndClose_true_clamp), closed(triple(tracebot:t31_CutAndClose_true, tracebot:hasClampClosingStep, _)), triple(tracebot:t31_CutAndClose_true_cut, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "10 CutAndClose: the clamp step succeeded"
    tell: "triple(tracebot:t31_CutAndClose_true_clamp, tracebot:is_successful, 'true'^^xsd:boolean)"
  - name: "10 CutAndClose, tube cut, clamp step passed"
    ask: "is_successful(tracebot:t31_CutAndClose_true)"
    expect: true
    rules: ['Success:CutAndClose']
  - name: "10 CutAndClose, clamp step failed: the action and its two steps"
    tell: "[has_type(tracebot:t31_CutAndClose_false, tracebot:'CutAndClose'), has_type(tracebot:t31_CutAndClose_false_cut, tracebot:'CutTube'), has_type(tracebot:t31_CutAndClose_false_clamp, tracebot:'CloseClamp'), triple(tracebot:t31_CutAndClose_false, tracebot:hasCuttingStep, tracebot:t31_CutAndClose_false_cut), closed(triple(tracebot:t31_CutAndClose_false, tracebot:hasCuttingStep, _)), triple(tracebot:t31_CutAndClose_false, tracebot:hasClampClosingStep, tracebot:t31_CutAndClose_false_clamp), closed(triple(tracebot:t31_CutAndClose_false, tracebot:hasClampClosingStep, _)), triple(tracebot:t31_CutAndClose_false_cut, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "10 CutAndClose: the clamp step failed"
    tell: "triple(tracebot:t31_CutAndClose_false_clamp, tracebot:is_successful, 'false'^^xsd:boolean)"
  - name: "10 CutAndClose, tube cut, clamp step failed"
    ask: "is_successful(tracebot:t31_CutAndClose_false)"
    expect: false
    rules: ['Success:CutAndClose']
  - name: "10 CutAndClose, clamp step not reported: the action and its two steps"
    tell: "[has_type(tracebot:t31_CutAndClose_unknown, tracebot:'CutAndClose'), has_type(tracebot:t31_CutAndClose_unknown_cut, tracebot:'CutTube'), has_type(tracebot:t31_CutAndClose_unknown_clamp, tracebot:'CloseClamp'), triple(tracebot:t31_CutAndClose_unknown, tracebot:hasCuttingStep, tracebot:t31_CutAndClose_unknown_cut), closed(triple(tracebot:t31_CutAndClose_unknown, tracebot:hasCuttingStep, _)), triple(tracebot:t31_CutAndClose_unknown, tracebot:hasClampClosingStep, tracebot:t31_CutAndClose_unknown_clamp), closed(triple(tracebot:t31_CutAndClose_unknown, tracebot:hasClampClosingStep, _)), triple(tracebot:t31_CutAndClose_unknown_cut, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "10 CutAndClose, tube cut, clamp step not reported"
    ask: "is_successful(tracebot:t31_CutAndClose_unknown)"
    expect: unknown
    rules: ['Success:CutAndClose']
  - name: "3.1 FitCanisterToDrain: the action, its insertion skill and the skill's six steps, each succeeded"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_true, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:'FitInsertableToInsertee'), triple(tracebot:t31_FitCanisterToDrain_true, tracebot:hasInsertionSkill, tracebot:t31_FitCanisterToDrain_true_skill), closed(triple(tracebot:t31_FitCanisterToDrain_true, tracebot:hasInsertionSkill, _)), has_type(tracebot:t31_FitCanisterToDrain_true_skill_locating, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_locating, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_locating_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_locating_task, tracebot:'TraceableLocating'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasLocatingStep, tracebot:t31_FitCanisterToDrain_true_skill_locating), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasLocatingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_locating, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_true_skill_grasping, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_grasping, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_grasping_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_grasping_task, soma:'Grasping'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasGraspingStep, tracebot:t31_FitCanisterToDrain_true_skill_grasping), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasGraspingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_grasping, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_true_skill_lifting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_lifting, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_lifting_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_lifting_task, soma:'Lifting'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasLiftingStep, tracebot:t31_FitCanisterToDrain_true_skill_lifting), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasLiftingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_lifting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_true_skill_inserting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_inserting, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_inserting_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_inserting_task, tracebot:'TraceableInserting'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasInsertingStep, tracebot:t31_FitCanisterToDrain_true_skill_inserting), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasInsertingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_inserting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_true_skill_releasing, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_releasing, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_releasing_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_releasing_task, soma:'Releasing'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasReleasingStep, tracebot:t31_FitCanisterToDrain_true_skill_releasing), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasReleasingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_releasing, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_true_skill_retracting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_true_skill_retracting, dul:executesTask, tracebot:t31_FitCanisterToDrain_true_skill_retracting_task), has_type(tracebot:t31_FitCanisterToDrain_true_skill_retracting_task, soma:'Retracting'), triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasRetractingStep, tracebot:t31_FitCanisterToDrain_true_skill_retracting), closed(triple(tracebot:t31_FitCanisterToDrain_true_skill, tracebot:hasRetractingStep, _)), triple(tracebot:t31_FitCanisterToDrain_true_skill_retracting, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "3.1 FitCanisterToDrain (check relative pose): the action and its verification"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_true, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_true_check, tracebot:'VerifyCanisterPose'), triple(tracebot:t31_FitCanisterToDrain_true, tracebot:isVerifiedBy, tracebot:t31_FitCanisterToDrain_true_check), closed(triple(tracebot:t31_FitCanisterToDrain_true, tracebot:isVerifiedBy, _))]"
  - name: "3.1 FitCanisterToDrain: the verification passed"
    tell: "triple(tracebot:t31_FitCanisterToDrain_true_check, tracebot:hasVerificationResult, 'true'^^xsd:boolean)"
  - name: "3.1 FitCanisterToDrain, skill succeeded, pose check passed"
    ask: "is_successful(tracebot:t31_FitCanisterToDrain_true)"
    expect: true
    rules: ['Success:FitCanisterToDrain']
  - name: "3.1 FitCanisterToDrain: the action, its insertion skill and the skill's six steps, each succeeded"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_false, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:'FitInsertableToInsertee'), triple(tracebot:t31_FitCanisterToDrain_false, tracebot:hasInsertionSkill, tracebot:t31_FitCanisterToDrain_false_skill), closed(triple(tracebot:t31_FitCanisterToDrain_false, tracebot:hasInsertionSkill, _)), has_type(tracebot:t31_FitCanisterToDrain_false_skill_locating, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_locating, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_locating_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_locating_task, tracebot:'TraceableLocating'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasLocatingStep, tracebot:t31_FitCanisterToDrain_false_skill_locating), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasLocatingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_locating, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_false_skill_grasping, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_grasping, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_grasping_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_grasping_task, soma:'Grasping'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasGraspingStep, tracebot:t31_FitCanisterToDrain_false_skill_grasping), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasGraspingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_grasping, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_false_skill_lifting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_lifting, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_lifting_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_lifting_task, soma:'Lifting'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasLiftingStep, tracebot:t31_FitCanisterToDrain_false_skill_lifting), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasLiftingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_lifting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_false_skill_inserting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_inserting, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_inserting_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_inserting_task, tracebot:'TraceableInserting'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasInsertingStep, tracebot:t31_FitCanisterToDrain_false_skill_inserting), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasInsertingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_inserting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_false_skill_releasing, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_releasing, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_releasing_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_releasing_task, soma:'Releasing'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasReleasingStep, tracebot:t31_FitCanisterToDrain_false_skill_releasing), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasReleasingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_releasing, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_false_skill_retracting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_false_skill_retracting, dul:executesTask, tracebot:t31_FitCanisterToDrain_false_skill_retracting_task), has_type(tracebot:t31_FitCanisterToDrain_false_skill_retracting_task, soma:'Retracting'), triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasRetractingStep, tracebot:t31_FitCanisterToDrain_false_skill_retracting), closed(triple(tracebot:t31_FitCanisterToDrain_false_skill, tracebot:hasRetractingStep, _)), triple(tracebot:t31_FitCanisterToDrain_false_skill_retracting, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "3.1 FitCanisterToDrain (check relative pose): the action and its verification"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_false, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_false_check, tracebot:'VerifyCanisterPose'), triple(tracebot:t31_FitCanisterToDrain_false, tracebot:isVerifiedBy, tracebot:t31_FitCanisterToDrain_false_check), closed(triple(tracebot:t31_FitCanisterToDrain_false, tracebot:isVerifiedBy, _))]"
  - name: "3.1 FitCanisterToDrain: the verification failed"
    tell: "triple(tracebot:t31_FitCanisterToDrain_false_check, tracebot:hasVerificationResult, 'false'^^xsd:boolean)"
  - name: "3.1 FitCanisterToDrain, skill succeeded, pose check failed"
    ask: "is_successful(tracebot:t31_FitCanisterToDrain_false)"
    expect: false
    rules: ['Success:FitCanisterToDrain']
  - name: "3.1 FitCanisterToDrain: the action, its insertion skill and the skill's six steps, each succeeded"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_unknown, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:'FitInsertableToInsertee'), triple(tracebot:t31_FitCanisterToDrain_unknown, tracebot:hasInsertionSkill, tracebot:t31_FitCanisterToDrain_unknown_skill), closed(triple(tracebot:t31_FitCanisterToDrain_unknown, tracebot:hasInsertionSkill, _)), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_locating, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_locating, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_locating_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_locating_task, tracebot:'TraceableLocating'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasLocatingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_locating), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasLocatingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_locating, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_grasping, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_grasping, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_grasping_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_grasping_task, soma:'Grasping'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasGraspingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_grasping), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasGraspingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_grasping, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_lifting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_lifting, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_lifting_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_lifting_task, soma:'Lifting'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasLiftingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_lifting), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasLiftingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_lifting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_inserting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_inserting, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_inserting_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_inserting_task, tracebot:'TraceableInserting'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasInsertingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_inserting), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasInsertingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_inserting, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_releasing, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_releasing, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_releasing_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_releasing_task, soma:'Releasing'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasReleasingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_releasing), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasReleasingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_releasing, tracebot:is_successful, 'true'^^xsd:boolean), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_retracting, tracebot:'PlanStep'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_retracting, dul:executesTask, tracebot:t31_FitCanisterToDrain_unknown_skill_retracting_task), has_type(tracebot:t31_FitCanisterToDrain_unknown_skill_retracting_task, soma:'Retracting'), triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasRetractingStep, tracebot:t31_FitCanisterToDrain_unknown_skill_retracting), closed(triple(tracebot:t31_FitCanisterToDrain_unknown_skill, tracebot:hasRetractingStep, _)), triple(tracebot:t31_FitCanisterToDrain_unknown_skill_retracting, tracebot:is_successful, 'true'^^xsd:boolean)]"
  - name: "3.1 FitCanisterToDrain (check relative pose): the action and its verification"
    tell: "[has_type(tracebot:t31_FitCanisterToDrain_unknown, tracebot:'FitCanisterToDrain'), has_type(tracebot:t31_FitCanisterToDrain_unknown_check, tracebot:'VerifyCanisterPose'), triple(tracebot:t31_FitCanisterToDrain_unknown, tracebot:isVerifiedBy, tracebot:t31_FitCanisterToDrain_unknown_check), closed(triple(tracebot:t31_FitCanisterToDrain_unknown, tracebot:isVerifiedBy, _))]"
  - name: "3.1 FitCanisterToDrain, skill succeeded, pose check not reported"
    ask: "is_successful(tracebot:t31_FitCanisterToDrain_unknown)"
    expect: unknown
    rules: ['Success:FitCanisterToDrain']
