//! Static tyre loads: how the weight of body, seat and wheels spreads over the four tyres.
//!
//! Four supports under a rigid body are statically indeterminate, so the loads follow from
//! the linear stiffness: solve K q = −m g and read the tyre compressions.

use nalgebra::DVector;

use crate::linear::LinearModel;
use crate::model::{Car, WHEEL};

/// Static load on each tyre, N.
pub fn static_tyre_loads(car: &Car) -> [f64; 4] {
    let model = LinearModel::of(car);
    let g = car.params().simulation.gravity;
    let n = model.dof_count();
    let inertia = car.dof_inertia();
    let gravity = DVector::from_iterator(
        n,
        model.dofs.iter().map(|&j| match j {
            crate::model::PITCH | crate::model::ROLL => 0.0,
            _ => -inertia[j] * g,
        }),
    );
    let sag = model
        .stiffness
        .clone()
        .lu()
        .solve(&gravity)
        .unwrap_or_else(|| unreachable!("a car on its tyres has a regular stiffness matrix"));
    let kt = car.params().wheels.tyre_stiffness;
    let mut loads = [0.0; 4];
    for (corner, load) in loads.iter_mut().enumerate() {
        let r = model
            .dofs
            .iter()
            .position(|&j| j == WHEEL + corner)
            .unwrap_or_else(|| unreachable!("every wheel is a DOF"));
        *load = -kt * sag[r];
    }
    loads
}
