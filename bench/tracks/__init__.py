"""Benchmark tracks, by name -> "module:Class" (imported lazily by the runner)."""

TRACKS = {
    "render": "bench.tracks.render:RenderTrack",
    "geometry": "bench.tracks.geometry:GeometryTrack",
    "loss_estimators": "bench.tracks.loss_estimators:LossEstimatorTrack",
    "materials": "bench.tracks.materials:MaterialsTrack",
    "stability": "bench.tracks.stability:StabilityTrack",
    "scan2material": "bench.tracks.scan2material:Scan2MaterialTrack",
    "longseq": "bench.tracks.longseq:LongSeqTrack",
}
