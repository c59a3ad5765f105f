//! The construction of the typed [`Scenario`] view from the prost types, with the checks later
//! stages rely on, and the way back (for the synthesiser and the tf.Example conversion).

use super::proto;
use super::scenario::*;
use prost::Message;

impl Scenario {
    pub fn encode(&self) -> Vec<u8> {
        self.to_proto().encode_to_vec()
    }

    pub fn from_proto(mut p: proto::Scenario) -> Result<Self, String> {
        let tracks: Vec<Track> = std::mem::take(&mut p.tracks)
            .into_iter()
            .map(track_from_proto)
            .collect();
        let mut map = RoadMap::default();
        for feature in std::mem::take(&mut p.map_features) {
            add_feature(&mut map, feature);
        }
        Self::from_parts(p, tracks, map)
    }

    /// [`from_proto`](Self::from_proto) with the tracks and the map already converted
    /// (`p.tracks` and `p.map_features` are not read).
    pub(super) fn from_parts(
        p: proto::Scenario,
        tracks: Vec<Track>,
        map: RoadMap,
    ) -> Result<Self, String> {
        if p.scenario_id.as_deref().unwrap_or("").is_empty() && tracks.is_empty() {
            return Err("no scenario_id and no tracks".into());
        }
        let current = p.current_time_index();
        if current < 0 {
            return Err(format!("field current_time_index: negative ({current})"));
        }
        let sdc_track_index = p.sdc_track_index().max(0) as usize;
        let mut first_index_of_id = std::collections::HashMap::with_capacity(tracks.len());
        for (index, track) in tracks.iter().enumerate() {
            if let Some(first) = first_index_of_id.insert(track.id, index) {
                return Err(format!(
                    "field tracks: track id {} at indices {first} and {index} (ids must be unique)",
                    track.id
                ));
            }
        }
        let mut listed = vec![false; tracks.len()];
        let mut tracks_to_predict = Vec::new();
        for r in &p.tracks_to_predict {
            let index = r.track_index();
            if index < 0 || index as usize >= tracks.len() {
                return Err(format!(
                    "field tracks_to_predict: track_index {index} out of range (0..{})",
                    tracks.len()
                ));
            }
            if !std::mem::replace(&mut listed[index as usize], true) {
                tracks_to_predict.push(RequiredPrediction {
                    track_index: index as usize,
                    difficulty: r.difficulty.unwrap_or(0),
                });
            }
        }
        if tracks_to_predict.len() > MAX_TRACKS_TO_PREDICT {
            return Err(format!(
                "field tracks_to_predict: {} distinct tracks (at most {MAX_TRACKS_TO_PREDICT}; WOMD lists up to 8)",
                tracks_to_predict.len()
            ));
        }
        let signals = p
            .dynamic_map_states
            .into_iter()
            .map(|d| {
                d.lane_states
                    .iter()
                    .map(|s| LaneSignal {
                        lane: s.lane(),
                        state: SignalState::from_raw(s.state.unwrap_or(0)),
                        stop_point: point_from_proto(s.stop_point.as_ref()),
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            id: p.scenario_id.unwrap_or_default(),
            timestamps: p.timestamps_seconds,
            current_time_index: current as usize,
            sdc_track_index,
            tracks,
            tracks_to_predict,
            objects_of_interest: p.objects_of_interest,
            map,
            signals,
        })
    }

    pub fn to_proto(&self) -> proto::Scenario {
        use proto::map_feature::FeatureData;
        let mut features = Vec::with_capacity(self.map.num_features());
        let m = &self.map;
        for l in &m.lanes {
            features.push(feature(l.id, FeatureData::Lane(lane_to_proto(l))));
        }
        for l in &m.road_lines {
            features.push(feature(
                l.id,
                FeatureData::RoadLine(proto::RoadLine {
                    r#type: Some(l.line_type.raw()),
                    polyline: points_to_proto(&l.polyline),
                }),
            ));
        }
        for e in &m.road_edges {
            features.push(feature(
                e.id,
                FeatureData::RoadEdge(proto::RoadEdge {
                    r#type: Some(e.edge_type.raw()),
                    polyline: points_to_proto(&e.polyline),
                }),
            ));
        }
        for s in &m.stop_signs {
            features.push(feature(
                s.id,
                FeatureData::StopSign(proto::StopSign {
                    lane: s.lanes.clone(),
                    position: Some(point_to_proto(&s.position)),
                }),
            ));
        }
        for c in &m.crosswalks {
            features.push(feature(
                c.id,
                FeatureData::Crosswalk(proto::Crosswalk {
                    polygon: points_to_proto(&c.polygon),
                }),
            ));
        }
        for b in &m.speed_bumps {
            features.push(feature(
                b.id,
                FeatureData::SpeedBump(proto::SpeedBump {
                    polygon: points_to_proto(&b.polygon),
                }),
            ));
        }
        for d in &m.driveways {
            features.push(feature(
                d.id,
                FeatureData::Driveway(proto::Driveway {
                    polygon: points_to_proto(&d.polygon),
                }),
            ));
        }
        proto::Scenario {
            scenario_id: Some(self.id.clone()),
            timestamps_seconds: self.timestamps.clone(),
            current_time_index: Some(self.current_time_index as i32),
            tracks: self
                .tracks
                .iter()
                .map(|t| proto::Track {
                    id: Some(t.id),
                    object_type: Some(t.agent_type.raw()),
                    states: t.states.iter().map(state_to_proto).collect(),
                })
                .collect(),
            dynamic_map_states: self
                .signals
                .iter()
                .map(|step| proto::DynamicMapState {
                    lane_states: step
                        .iter()
                        .map(|s| proto::TrafficSignalLaneState {
                            lane: Some(s.lane),
                            state: Some(s.state.raw()),
                            stop_point: Some(point_to_proto(&s.stop_point)),
                        })
                        .collect(),
                })
                .collect(),
            map_features: features,
            sdc_track_index: Some(self.sdc_track_index as i32),
            objects_of_interest: self.objects_of_interest.clone(),
            tracks_to_predict: self
                .tracks_to_predict
                .iter()
                .map(|r| proto::RequiredPrediction {
                    track_index: Some(r.track_index as i32),
                    difficulty: Some(r.difficulty),
                })
                .collect(),
        }
    }
}

fn feature(id: i64, data: proto::map_feature::FeatureData) -> proto::MapFeature {
    proto::MapFeature {
        id: Some(id),
        feature_data: Some(data),
    }
}

pub(super) fn track_from_proto(t: proto::Track) -> Track {
    Track {
        id: t.id(),
        agent_type: AgentType::from_raw(t.object_type.unwrap_or(0)),
        states: t.states.iter().map(state_from_proto).collect(),
    }
}

pub(super) fn state_from_proto(s: &proto::ObjectState) -> ObjectState {
    ObjectState {
        x: s.center_x(),
        y: s.center_y(),
        z: s.center_z(),
        length: s.length(),
        width: s.width(),
        height: s.height(),
        heading: s.heading(),
        vx: s.velocity_x(),
        vy: s.velocity_y(),
        valid: s.valid(),
    }
}

fn state_to_proto(s: &ObjectState) -> proto::ObjectState {
    if !s.valid
        && *s
            == (ObjectState {
                z: s.z,
                ..Default::default()
            })
    {
        // As Waymo writes most invalid states: only z and the flag.
        return proto::ObjectState {
            center_z: Some(s.z),
            valid: Some(false),
            ..Default::default()
        };
    }
    proto::ObjectState {
        center_x: Some(s.x),
        center_y: Some(s.y),
        center_z: Some(s.z),
        length: Some(s.length),
        width: Some(s.width),
        height: Some(s.height),
        heading: Some(s.heading),
        velocity_x: Some(s.vx),
        velocity_y: Some(s.vy),
        valid: Some(s.valid),
    }
}

pub(super) fn point_from_proto(p: Option<&proto::MapPoint>) -> MapPoint {
    p.map(|p| MapPoint {
        x: p.x(),
        y: p.y(),
        z: p.z(),
    })
    .unwrap_or_default()
}

fn point_to_proto(p: &MapPoint) -> proto::MapPoint {
    proto::MapPoint {
        x: Some(p.x),
        y: Some(p.y),
        z: Some(p.z),
    }
}

fn points_from_proto(points: &[proto::MapPoint]) -> Vec<MapPoint> {
    points.iter().map(|p| point_from_proto(Some(p))).collect()
}

fn points_to_proto(points: &[MapPoint]) -> Vec<proto::MapPoint> {
    points.iter().map(point_to_proto).collect()
}

fn boundary_from_proto(b: &proto::BoundarySegment) -> BoundarySegment {
    BoundarySegment {
        lane_start_index: b.lane_start_index(),
        lane_end_index: b.lane_end_index(),
        boundary_feature_id: b.boundary_feature_id(),
        boundary_type: RoadLineType::from_raw(b.boundary_type.unwrap_or(0)),
    }
}

fn boundary_to_proto(b: &BoundarySegment) -> proto::BoundarySegment {
    proto::BoundarySegment {
        lane_start_index: Some(b.lane_start_index),
        lane_end_index: Some(b.lane_end_index),
        boundary_feature_id: Some(b.boundary_feature_id),
        boundary_type: Some(b.boundary_type.raw()),
    }
}

fn neighbor_from_proto(n: &proto::LaneNeighbor) -> LaneNeighbor {
    LaneNeighbor {
        feature_id: n.feature_id(),
        self_start_index: n.self_start_index(),
        self_end_index: n.self_end_index(),
        neighbor_start_index: n.neighbor_start_index(),
        neighbor_end_index: n.neighbor_end_index(),
    }
}

fn neighbor_to_proto(n: &LaneNeighbor) -> proto::LaneNeighbor {
    proto::LaneNeighbor {
        feature_id: Some(n.feature_id),
        self_start_index: Some(n.self_start_index),
        self_end_index: Some(n.self_end_index),
        neighbor_start_index: Some(n.neighbor_start_index),
        neighbor_end_index: Some(n.neighbor_end_index),
        boundaries: Vec::new(),
    }
}

fn lane_to_proto(l: &Lane) -> proto::LaneCenter {
    proto::LaneCenter {
        speed_limit_mph: Some(l.speed_limit_mph),
        r#type: Some(l.lane_type.raw()),
        interpolating: Some(l.interpolating),
        polyline: points_to_proto(&l.polyline),
        entry_lanes: l.entry_lanes.clone(),
        exit_lanes: l.exit_lanes.clone(),
        left_neighbors: l.left_neighbors.iter().map(neighbor_to_proto).collect(),
        right_neighbors: l.right_neighbors.iter().map(neighbor_to_proto).collect(),
        left_boundaries: l.left_boundaries.iter().map(boundary_to_proto).collect(),
        right_boundaries: l.right_boundaries.iter().map(boundary_to_proto).collect(),
    }
}

pub(super) fn add_feature(map: &mut RoadMap, f: proto::MapFeature) {
    use proto::map_feature::FeatureData;
    let id = f.id();
    match f.feature_data {
        Some(FeatureData::Lane(l)) => map.lanes.push(Lane {
            id,
            lane_type: LaneType::from_raw(l.r#type.unwrap_or(0)),
            speed_limit_mph: l.speed_limit_mph(),
            interpolating: l.interpolating(),
            polyline: points_from_proto(&l.polyline),
            entry_lanes: l.entry_lanes,
            exit_lanes: l.exit_lanes,
            left_neighbors: l.left_neighbors.iter().map(neighbor_from_proto).collect(),
            right_neighbors: l.right_neighbors.iter().map(neighbor_from_proto).collect(),
            left_boundaries: l.left_boundaries.iter().map(boundary_from_proto).collect(),
            right_boundaries: l.right_boundaries.iter().map(boundary_from_proto).collect(),
        }),
        Some(FeatureData::RoadLine(l)) => map.road_lines.push(RoadLine {
            id,
            line_type: RoadLineType::from_raw(l.r#type.unwrap_or(0)),
            polyline: points_from_proto(&l.polyline),
        }),
        Some(FeatureData::RoadEdge(e)) => map.road_edges.push(RoadEdge {
            id,
            edge_type: RoadEdgeType::from_raw(e.r#type.unwrap_or(0)),
            polyline: points_from_proto(&e.polyline),
        }),
        Some(FeatureData::StopSign(s)) => map.stop_signs.push(StopSign {
            id,
            lanes: s.lane,
            position: point_from_proto(s.position.as_ref()),
        }),
        Some(FeatureData::Crosswalk(c)) => map.crosswalks.push(MapPolygon {
            id,
            polygon: points_from_proto(&c.polygon),
        }),
        Some(FeatureData::SpeedBump(b)) => map.speed_bumps.push(MapPolygon {
            id,
            polygon: points_from_proto(&b.polygon),
        }),
        Some(FeatureData::Driveway(d)) => map.driveways.push(MapPolygon {
            id,
            polygon: points_from_proto(&d.polygon),
        }),
        None => {}
    }
}
