// TEMPORARY placeholder for the pictures branch: not to be committed.
pub struct Axis {
    pub name: String,
    pub low: f64,
    pub high: f64,
}
pub struct ObservationDot {
    pub cost: f64,
    pub y: f64,
    pub budget: usize,
}
pub struct BeliefPoint {
    pub cost: f64,
    pub mean: f64,
    pub std: Option<f64>,
}
pub struct ObservationsChart<'a> {
    pub budgets: &'a [u64],
    pub dots: &'a [ObservationDot],
    pub belief: &'a [BeliefPoint],
    pub maximize: bool,
}
pub fn observations_svg(c: &ObservationsChart) -> String {
    let mut s =
        String::from("<svg width=\"640\" height=\"420\" xmlns=\"http://www.w3.org/2000/svg\">");
    for d in c.dots {
        s += &format!("<circle cx=\"{}\" cy=\"{}\" r=\"2\"/>", d.cost, d.y);
    }
    s + "</svg>"
}
pub struct PathChart<'a> {
    pub path: &'a [Vec<f64>],
    pub space: &'a [Axis],
    pub task: Option<crate::rl::Task>,
    pub x: usize,
    pub y: usize,
}
pub fn path_svg(c: &PathChart) -> String {
    let k = if c.task.is_some() { 2 } else { 1 };
    let mut s =
        String::from("<svg width=\"640\" height=\"420\" xmlns=\"http://www.w3.org/2000/svg\">");
    for _ in 0..c.path.len() * k {
        s += "<circle cx=\"1\" cy=\"1\" r=\"2\"/>";
    }
    s + "</svg>"
}
pub struct HeatMap<'a> {
    pub x: &'a Axis,
    pub y: &'a Axis,
    pub nx: usize,
    pub ny: usize,
    pub mean: &'a [f64],
    pub points: &'a [(f64, f64)],
    pub best: Option<(f64, f64)>,
    pub maximize: bool,
}
pub fn cell_centres(x: &Axis, y: &Axis, nx: usize, ny: usize) -> Vec<(f64, f64)> {
    let mut v = vec![];
    for j in 0..ny {
        for i in 0..nx {
            v.push((
                x.low + (i as f64 + 0.5) * (x.high - x.low) / nx as f64,
                y.low + (j as f64 + 0.5) * (y.high - y.low) / ny as f64,
            ));
        }
    }
    v
}
pub fn posterior_svg(h: &HeatMap) -> String {
    let mut s =
        String::from("<svg width=\"640\" height=\"420\" xmlns=\"http://www.w3.org/2000/svg\">");
    for _ in h.points {
        s += "<circle cx=\"1\" cy=\"1\" r=\"2\"/>";
    }
    s + "</svg>"
}
