mod formfinding;
mod jacobians;
mod statics;
