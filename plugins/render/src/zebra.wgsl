// Reflection lines ("zebra"): the view ray reflected in each face, looked up in an environment
// of parallel light stripes. The normal is the face's own, from the screen-space derivatives
// of the position, so that the stripes break at every kink between panels exactly as a glass
// or steel facade would reflect them; smooth normals would hide the kinks.
#import bevy_pbr::forward_io::VertexOutput
#import bevy_pbr::mesh_view_bindings::view

// x: stripes per radian of the reflected ray's elevation, y: 1 for interpolated normals.
@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> params: vec4<f32>;

@fragment
fn fragment(mesh: VertexOutput) -> @location(0) vec4<f32> {
    let p = mesh.world_position.xyz;
    var n = normalize(cross(dpdx(p), dpdy(p)));
    if (params.y > 0.5) {
        n = normalize(mesh.world_normal);
    }
    let d = normalize(p - view.world_position);
    let r = reflect(d, n);
    // Stripes of constant elevation about the horizontal x axis of the environment (z is up).
    let t = atan2(r.z, r.y);
    let stripe = fract(t * params.x / 6.2831853);
    // A little anti-aliasing across the stripe edges.
    let w = fwidth(t * params.x / 6.2831853);
    let edge = smoothstep(0.5 - w, 0.5 + w, stripe) - smoothstep(1.0 - w, 1.0, stripe);
    let c = mix(0.06, 0.96, edge);
    return vec4<f32>(c, c, c, 1.0);
}
