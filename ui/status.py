"""What the World panel shows, as plain functions of the World (tests call them directly)."""
from ..addon import properties, storage, world as world_io


def status_lines(world):
    """Lines describing the world's source and its stored model."""
    try:
        env, background = world_io.find_environment(world)
    except world_io.WorldError as err:
        return [str(err)]
    lines = [f"Source: {env.image.name} ({env.projection.replace('_', ' ').title()}, "
             f"strength {background.inputs['Strength'].default_value:g})"]
    group = properties.read(world)
    try:
        storage.sh_coefficients(group)
    except storage.StorageError:
        return lines + ["Not projected yet"]
    return lines + [
        f"Model: SH, {group['bands']} bands ({group['bands'] ** 2} coefficients), window {group.get('window', 'NONE').title()}",
        f"Irradiance error: {100 * group['error_rel_rms']:.2f} % RMS, max {100 * group['error_max_rel']:.1f} %",
        f"Projected in {group['project_time_s']:.2f} s",
    ]
