//! The geofence, as PX4's navigator and commander keep it: the uploaded plan's inclusion and
//! exclusion polygons and circles (a polygon or circle that does not allow home is dropped, as is
//! one that does not allow the vehicle when it flies and GF_ACTION acts), GF_MAX_HOR_DIST and
//! GF_MAX_VER_DIST from home (0: off), checked every 200 ms of simulated time on the position
//! estimate; a breach sends its STATUSTEXT and GF_ACTION (0 none, 1 warning, 2 Hold where it is,
//! 3 Return, 4 terminate, 5 Land). The action fires when a breach starts; a client may then fly
//! out of the failsafe's mode (PX4: user takeover), and the next breach fires again. As in PX4
//! today, the breach is not predicted ahead of the vehicle. Arming is refused outside the fence.

use super::{text, Commander, Now, Reply, View};
use crate::link::codec::{FenceItem, MissionItem};
use crate::link::FlightMode;
use crate::math::Vec3;
use crate::vehicle::params::Param;
use mavlink::dialects::common::MavSeverity;

/// How often the fence is checked, s of simulated time (PX4's navigator: 200 ms).
const CHECK_INTERVAL_S: f64 = 0.2;

/// One area of the fence, in the local frame (north, east; m).
#[derive(Debug, Clone, PartialEq)]
enum Area {
    Polygon { inclusion: bool, vertices_ne_m: Vec<(f64, f64)> },
    Circle { inclusion: bool, centre_ne_m: (f64, f64), radius_m: f64 },
}

impl Area {
    /// The point is inside the area (PNPOLY, W. R. Franklin, for the polygon, as PX4 does it).
    fn contains(&self, n: f64, e: f64) -> bool {
        match self {
            Area::Polygon { vertices_ne_m: v, .. } => {
                let mut inside = false;
                let mut j = v.len() - 1;
                for i in 0..v.len() {
                    let ((ni, ei), (nj, ej)) = (v[i], v[j]);
                    if (ei >= e) != (ej >= e) && n <= (nj - ni) * (e - ei) / (ej - ei) + ni {
                        inside = !inside;
                    }
                    j = i;
                }
                inside
            }
            Area::Circle { centre_ne_m: (cn, ce), radius_m, .. } => (n - cn).hypot(e - ce) < *radius_m,
        }
    }

    /// The point may be there: inside an inclusion, outside an exclusion.
    fn allows(&self, n: f64, e: f64) -> bool {
        let inclusion = match self {
            Area::Polygon { inclusion, .. } | Area::Circle { inclusion, .. } => *inclusion,
        };
        self.contains(n, e) == inclusion
    }
}

/// What a check found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Breach {
    /// Beyond GF_MAX_HOR_DIST from home: by how much, m.
    pub max_distance_m: Option<f64>,
    /// Higher than GF_MAX_VER_DIST above home: by how much, m.
    pub max_altitude_m: Option<f64>,
    /// Outside an inclusion or inside an exclusion area.
    pub area: bool,
}

impl Breach {
    pub fn any(&self) -> bool {
        self.max_distance_m.is_some() || self.max_altitude_m.is_some() || self.area
    }
}

/// The fence as flown: the areas built from the stored plan, and the last check.
#[derive(Debug, Clone, Default)]
pub(super) struct Geofence {
    /// The fence plan's opaque id the areas were built from (0: the empty plan at boot).
    built_from: u32,
    areas: Vec<Area>,
    last_check_s: Option<f64>,
    breach: Breach,
}

impl Commander {
    /// The areas of the stored fence plan (polygons are runs of vertices; the plan was checked at
    /// upload).
    fn fence_areas(&self) -> Vec<Area> {
        let items = &self.mission.fence;
        let ne = |item: &MissionItem| {
            let (lat, lon) = item.lat_lon_deg();
            let p = self.origin.to_ned(lat, lon, self.origin.alt_amsl_m);
            (p.x, p.y)
        };
        let mut areas = Vec::new();
        let mut i = 0;
        while i < items.len() {
            match items[i].fence() {
                Some(FenceItem::Vertex { inclusion, vertex_count }) => {
                    let n = usize::from(vertex_count).max(1);
                    let vertices_ne_m: Vec<(f64, f64)> = items[i..(i + n).min(items.len())].iter().map(ne).collect();
                    areas.push(Area::Polygon { inclusion, vertices_ne_m });
                    i += n;
                }
                Some(FenceItem::Circle { inclusion, radius_m }) => {
                    areas.push(Area::Circle { inclusion, centre_ne_m: ne(&items[i]), radius_m });
                    i += 1;
                }
                Some(FenceItem::ReturnPoint) | None => i += 1,
            }
        }
        areas
    }

    /// Rebuilds the areas when the fence plan changed: drops (with PX4's STATUSTEXT) an area that
    /// does not allow home, or the vehicle when it flies and GF_ACTION acts.
    fn rebuild_fence(&mut self, view: &View, out: &mut Vec<Reply>) {
        self.geofence.built_from = self.mission.fence_opaque_id;
        let home = self.home_n_m;
        let flying = self.armed && !self.landing.landed && self.params.int(Param::GF_ACTION) != 0;
        let mut kept = Vec::new();
        for area in self.fence_areas() {
            if !area.allows(home.x, home.y) {
                out.push(text(MavSeverity::MAV_SEVERITY_CRITICAL, "Geofence invalid, doesn't contain Home position"));
            } else if flying && !area.allows(view.p_n_m.x, view.p_n_m.y) {
                out.push(text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Geofence invalid, doesn't contain vehicle position",
                ));
            } else {
                kept.push(area);
            }
        }
        self.geofence.areas = kept;
    }

    /// What the fence says of a vehicle at `p_n_m` (horizontal checks only with a horizontal
    /// position estimate, the altitude only with a vertical one).
    pub(super) fn fence_breach(&self, p_n_m: Vec3, view: &View) -> Breach {
        let home = self.home_n_m;
        let mut breach = Breach::default();
        if view.estimate.horizontal_ok {
            let max_hor = self.p(Param::GF_MAX_HOR_DIST);
            let d = (p_n_m.x - home.x).hypot(p_n_m.y - home.y);
            if max_hor > 0.0 && d >= max_hor {
                breach.max_distance_m = Some(d - max_hor);
            }
            breach.area = !self.geofence.areas.iter().all(|a| a.allows(p_n_m.x, p_n_m.y));
        }
        if view.estimate.vertical_ok {
            let max_ver = self.p(Param::GF_MAX_VER_DIST);
            let above = home.z - p_n_m.z;
            if max_ver > 0.0 && above >= max_ver {
                breach.max_altitude_m = Some(above - max_ver);
            }
        }
        breach
    }

    /// The pre-arm check of the fence: not outside it when GF_ACTION acts.
    pub(super) fn fence_prearm(&self, view: &View) -> Result<(), String> {
        if self.params.int(Param::GF_ACTION) != 0 && self.fence_breach(view.p_n_m, view).any() {
            return Err("vehicle outside geofence".into());
        }
        Ok(())
    }

    /// A fence or a distance limit is in force (SYS_STATUS reports the geofence then).
    pub fn geofence_enabled(&self) -> bool {
        !self.geofence.areas.is_empty() || self.p(Param::GF_MAX_HOR_DIST) > 0.0 || self.p(Param::GF_MAX_VER_DIST) > 0.0
    }

    /// The last check found the vehicle outside the fence.
    pub fn geofence_breached(&self) -> bool {
        self.geofence.breach.any()
    }

    /// Every tick: rebuild a changed fence; every CHECK_INTERVAL_S while armed, check it and act
    /// on a breach that starts.
    pub(super) fn geofence_tick(&mut self, now: Now, view: &View, out: &mut Vec<Reply>) {
        if self.geofence.built_from != self.mission.fence_opaque_id {
            self.rebuild_fence(view, out);
        }
        if !self.armed {
            self.geofence.breach = Breach::default();
            self.geofence.last_check_s = None;
            return;
        }
        if self.geofence.last_check_s.is_some_and(|t| now.sim_s - t < CHECK_INTERVAL_S) {
            return;
        }
        self.geofence.last_check_s = Some(now.sim_s);
        let breach = self.fence_breach(view.p_n_m, view);
        let before = std::mem::replace(&mut self.geofence.breach, breach);
        let action = self.params.int(Param::GF_ACTION);
        if !breach.any() || before.any() || action == 0 || self.landing.landed {
            return;
        }
        let critical = MavSeverity::MAV_SEVERITY_CRITICAL;
        if let Some(by) = breach.max_distance_m {
            out.push(text(critical, &format!("Geofence exceeded max distance by {by:.1} m")));
        }
        if let Some(by) = breach.max_altitude_m {
            out.push(text(critical, &format!("Geofence exceeded max altitude by {by:.1} m")));
        }
        if breach.area {
            out.push(text(critical, "Geofence violated"));
        }
        let mode = match action {
            2 => FlightMode::Hold,
            3 => FlightMode::Return,
            5 => FlightMode::Land,
            4 => {
                self.terminate(Some("Geofence breached: flight terminated"), out);
                return;
            }
            _ => return, // 1: the warning only
        };
        out.push(text(critical, &format!("Geofence breached: switching to {}", mode.name())));
        if mode != self.mode || mode == FlightMode::Hold {
            // Hold: where it is now (PX4 loiters at the current position).
            self.failsafe_to(now, mode, view, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_and_circles_include_and_exclude_as_px4_reads_them() {
        let square = Area::Polygon {
            inclusion: true,
            vertices_ne_m: vec![(10.0, -10.0), (10.0, 10.0), (-10.0, 10.0), (-10.0, -10.0)],
        };
        assert!(square.allows(0.0, 0.0) && square.allows(9.9, -9.9));
        assert!(!square.allows(10.5, 0.0) && !square.allows(0.0, -11.0));
        // A concave L: the notch is outside.
        let l = Area::Polygon {
            inclusion: false,
            vertices_ne_m: vec![(0.0, 0.0), (20.0, 0.0), (20.0, 5.0), (5.0, 5.0), (5.0, 20.0), (0.0, 20.0)],
        };
        assert!(!l.allows(2.0, 2.0) && !l.allows(15.0, 2.0) && !l.allows(2.0, 15.0));
        assert!(l.allows(15.0, 15.0), "the notch of an exclusion L may be flown");
        let circle = Area::Circle { inclusion: false, centre_ne_m: (100.0, 0.0), radius_m: 20.0 };
        assert!(!circle.allows(90.0, 5.0) && circle.allows(70.0, 0.0));
    }
}
